// JPEG decoding through libjpeg(-turbo) (png_decoder.h). libjpeg reports errors by longjmp from
// its error_exit: the frames it skips hold no object with a destructor, and the exception is
// thrown only after setjmp has returned.

#include <csetjmp>
#include <cstddef>
#include <cstdio>
#include <new>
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

/// The decompressor and its error handling, owned by decode_jpeg: setjmp is called in
/// read_with_libjpeg, and what libjpeg changes after it must not be a local of that function.
struct JpegReader {
  jpeg_decompress_struct info;
  jpeg_error_mgr errors;  // info.err points here; on_error finds the reader from it
  std::jmp_buf jump;
  char text[JMSG_LENGTH_MAX] = "";
};

JpegReader& reader_of(j_common_ptr info) {
  return *reinterpret_cast<JpegReader*>(reinterpret_cast<char*>(info->err) -
                                        offsetof(JpegReader, errors));
}

[[noreturn]] void on_error(j_common_ptr info) {
  JpegReader& reader = reader_of(info);
  (*info->err->format_message)(info, reader.text);
  std::longjmp(reader.jump, 1);
}

/// Warnings are dropped, but for a file that ends early: libjpeg would fill the missing rows
/// with grey and carry on, and a truncated frame must not become a silently wrong one. A file that
/// lacks only its end marker is refused too: libjpeg-turbo's entropy decoder reads past the last
/// row's data, so the warning comes before the last row either way.
void on_message(j_common_ptr info, int level) {
  if (level < 0 && info->err->msg_code == JWRN_JPEG_EOF) on_error(info);
}

/// Frames larger than this are not a camera's; also the bound on libjpeg's working memory, which
/// a progressive file's header could otherwise make it allocate at any size.
constexpr long kMaxPixels = 1L << 28;

/// Decodes into `rgb` (resized to the image) and returns true, or false with `r.text` set.
bool read_with_libjpeg(const std::vector<std::uint8_t>& bytes, ColorImage& rgb, JpegReader& r) {
  r.info.err = jpeg_std_error(&r.errors);
  r.errors.error_exit = on_error;
  r.errors.emit_message = on_message;
  if (setjmp(r.jump)) {
    jpeg_destroy_decompress(&r.info);
    return false;
  }
  jpeg_create_decompress(&r.info);
  r.info.mem->max_memory_to_use = 6 * kMaxPixels;
  jpeg_mem_src(&r.info, bytes.data(), static_cast<unsigned long>(bytes.size()));
  jpeg_read_header(&r.info, TRUE);
  const char* refused = nullptr;
  if (r.info.jpeg_color_space == JCS_CMYK || r.info.jpeg_color_space == JCS_YCCK) {
    refused = "CMYK JPEGs are not colour frames";
  } else if (long(r.info.image_width) * long(r.info.image_height) > kMaxPixels) {
    refused = "the image is larger than any camera frame";
  }
  if (!refused) {
    r.info.out_color_space = JCS_RGB;
    jpeg_start_decompress(&r.info);
    if (r.info.output_components != 3) refused = "unsupported JPEG layout";
  }
  if (!refused) {
    try {
      rgb = ColorImage::uninitialized(int(r.info.output_width), int(r.info.output_height));
    } catch (const std::bad_alloc&) {
      refused = "out of memory for the image";
    }
  }
  if (refused) {
    std::snprintf(r.text, sizeof r.text, "%s", refused);
    jpeg_destroy_decompress(&r.info);
    return false;
  }
  while (r.info.output_scanline < r.info.output_height) {
    JSAMPROW row = rgb.pixel(0, int(r.info.output_scanline));
    jpeg_read_scanlines(&r.info, &row, 1);
  }
  jpeg_finish_decompress(&r.info);
  jpeg_destroy_decompress(&r.info);
  return true;
}

}  // namespace

ColorImage decode_jpeg(const std::vector<std::uint8_t>& bytes, const std::filesystem::path& file) {
  ColorImage rgb;
  JpegReader reader;
  if (!read_with_libjpeg(bytes, rgb, reader)) {
    throw InputError(file, std::string("corrupt JPEG: ") + reader.text);
  }
  return rgb;
}

}  // namespace mm::detail
