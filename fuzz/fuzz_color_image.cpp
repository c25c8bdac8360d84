// Colour image decoding (8-bit PNG or JPEG, grey, BGR or BGRA) with its checks.

#include "fuzz_input.h"
#include "multimesh/data/io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  // The extension does not choose the codec (OpenCV sniffs the bytes), so PNG and JPEG share one.
  const auto file = mm::fuzz::write_input("color.png", data, size);
  mm::fuzz::expect_result_or_input_error([&] {
    const mm::ColorImage image = mm::read_color_image(file);
    MM_FUZZ_CHECK(image.width > 0 && image.height > 0);
    MM_FUZZ_CHECK(image.data.size() == std::size_t(image.width) * std::size_t(image.height) * 3);
  });
  return 0;
}
