// 16-bit depth PNG decoding with its bit-depth and channel checks.

#include <cmath>

#include "fuzz_input.h"
#include "multimesh/data/io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = mm::fuzz::write_input("depth.png", data, size);
  mm::fuzz::expect_result_or_input_error([&] {
    const mm::DepthImage depth = mm::read_depth_png(file, 5000.0);
    MM_FUZZ_CHECK(depth.width > 0 && depth.height > 0);
    MM_FUZZ_CHECK(depth.data.size() == std::size_t(depth.width) * std::size_t(depth.height));
    for (float z : depth.data) MM_FUZZ_CHECK(std::isfinite(z) && z >= 0);
  });
  return 0;
}
