// JPEG decoding through libjpeg(-turbo) (png_decoder.h). libjpeg reports errors by longjmp from
// its error_exit: the frames it skips hold no object with a destructor, and the exception is
// thrown only after setjmp has returned.

#include <csetjmp>
#include <cstddef>
#include <cstdio>
#include <string>

// After <cstddef> and <cstdio>: jpeglib.h uses size_t and FILE without including their headers.
// clang-format off
#include <jpeglib.h>
#include <jerror.h>
// clang-format on

#include "multimesh/data/error.h"
#include "png_decoder.h"

namespace mm::detail {
namespace {

struct ErrorManager {
  jpeg_error_mgr base;  // first: libjpeg hands back a pointer to it
  std::jmp_buf jump;
  char text[JMSG_LENGTH_MAX] = "";
};

[[noreturn]] void on_error(j_common_ptr info) {
  auto* errors = reinterpret_cast<ErrorManager*>(info->err);
  (*info->err->format_message)(info, errors->text);
  std::longjmp(errors->jump, 1);
}

/// Warnings are dropped, but for a file that ends early: libjpeg would fill the missing rows
/// with grey and carry on, and a truncated frame must not become a silently wrong one.
void on_message(j_common_ptr info, int level) {
  if (level < 0 && info->err->msg_code == JWRN_JPEG_EOF) on_error(info);
}

/// Decodes into `rgb` (resized to the image) and returns true, or false with `errors.text` set.
bool read_with_libjpeg(const std::vector<std::uint8_t>& bytes, ColorImage& rgb,
                       ErrorManager& errors) {
  jpeg_decompress_struct info;
  info.err = jpeg_std_error(&errors.base);
  errors.base.error_exit = on_error;
  errors.base.emit_message = on_message;
  if (setjmp(errors.jump)) {
    jpeg_destroy_decompress(&info);
    return false;
  }
  jpeg_create_decompress(&info);
  jpeg_mem_src(&info, bytes.data(), static_cast<unsigned long>(bytes.size()));
  jpeg_read_header(&info, TRUE);
  if (info.jpeg_color_space == JCS_CMYK || info.jpeg_color_space == JCS_YCCK) {
    std::snprintf(errors.text, sizeof errors.text, "CMYK JPEGs are not colour frames");
    jpeg_destroy_decompress(&info);
    return false;
  }
  info.out_color_space = JCS_RGB;
  jpeg_start_decompress(&info);
  if (info.output_components != 3 || info.output_width > 65535 || info.output_height > 65535) {
    std::snprintf(errors.text, sizeof errors.text, "unsupported JPEG layout");
    jpeg_destroy_decompress(&info);
    return false;
  }
  rgb = ColorImage::uninitialized(int(info.output_width), int(info.output_height));
  while (info.output_scanline < info.output_height) {
    JSAMPROW row = rgb.pixel(0, int(info.output_scanline));
    jpeg_read_scanlines(&info, &row, 1);
  }
  jpeg_finish_decompress(&info);
  jpeg_destroy_decompress(&info);
  return true;
}

}  // namespace

ColorImage decode_jpeg(const std::vector<std::uint8_t>& bytes, const std::filesystem::path& file) {
  ColorImage rgb;
  ErrorManager errors;
  if (!read_with_libjpeg(bytes, rgb, errors)) {
    throw InputError(file, std::string("corrupt JPEG: ") + errors.text);
  }
  return rgb;
}

}  // namespace mm::detail
