// depth.txt / rgb.txt image lists (`timestamp path`).

#include <cmath>

#include "fuzz_input.h"
#include "multimesh/data/sequence.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = mm::fuzz::write_input("depth.txt", data, size);
  mm::fuzz::expect_result_or_input_error([&] {
    const std::vector<mm::ImageEntry> entries = mm::read_image_list(file);
    for (std::size_t i = 0; i < entries.size(); ++i) {
      MM_FUZZ_CHECK(std::isfinite(entries[i].timestamp));
      MM_FUZZ_CHECK(i == 0 || entries[i].timestamp > entries[i - 1].timestamp);
      MM_FUZZ_CHECK(!entries[i].relative_path.empty());
    }
  });
  return 0;
}
