// PNG through libpng (png_decoder.h): the layouts our decoder leaves (palette, interlaced, 1-, 2-
// and 4-bit grey) and every PNG we write. libpng reports errors by longjmp: no object with a
// destructor lives in the frames between setjmp and the libpng calls (buffers are thread_local or
// the caller's), and the error is turned into an exception only after setjmp has returned.

#include <png.h>

#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <string>

#include "multimesh/data/error.h"
#include "png_decoder.h"

namespace mm::detail {
namespace {

/// libpng's error text, kept for the exception (libpng owns the string it passes).
struct ErrorText {
  char text[200] = "";
};

[[noreturn]] void on_error(png_structp png, png_const_charp message) {
  auto* error = static_cast<ErrorText*>(png_get_error_ptr(png));
  std::snprintf(error->text, sizeof error->text, "%s", message);
  png_longjmp(png, 1);
}

void on_warning(png_structp, png_const_charp) {}

struct MemoryReader {
  const std::uint8_t* data;
  std::size_t size, at;
};

void read_from_memory(png_structp png, png_bytep out, png_size_t n) {
  auto* reader = static_cast<MemoryReader*>(png_get_io_ptr(png));
  if (n > reader->size - reader->at) png_error(png, "truncated");
  std::memcpy(out, reader->data + reader->at, n);
  reader->at += n;
}

void append_to_buffer(png_structp png, png_bytep in, png_size_t n) {
  auto* out = static_cast<std::vector<std::uint8_t>*>(png_get_io_ptr(png));
  bool out_of_memory = false;
  try {
    out->insert(out->end(), in, in + n);
  } catch (const std::bad_alloc&) {
    out_of_memory = true;  // png_error longjmps: not from inside the handler
  }
  if (out_of_memory) png_error(png, "out of memory");
}

void flush_nothing(png_structp) {}

/// Reads the whole image into `pixels` (rows of `row_bytes`), expanded to 8 or 16 bits per
/// sample; returns false with `error` set if libpng failed.
bool read_with_libpng(const std::vector<std::uint8_t>& bytes, PngView& view, ErrorText& error) {
  thread_local std::vector<std::uint8_t> pixels;
  thread_local std::vector<png_bytep> rows;
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, &error, on_error, on_warning);
  if (!png) return false;
  png_infop info = png_create_info_struct(png);
  MemoryReader reader{bytes.data(), bytes.size(), 0};
  if (!info) {
    png_destroy_read_struct(&png, &info, nullptr);
    return false;
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    return false;
  }
  // A header may claim any size: a frame larger than 65535 pixels a side is not a camera's.
  png_set_user_limits(png, 65535, 65535);
  png_set_read_fn(png, &reader, read_from_memory);
  png_read_info(png, info);
  const int color_type = png_get_color_type(png, info);
  if (color_type == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if (color_type == PNG_COLOR_TYPE_GRAY && png_get_bit_depth(png, info) < 8) {
    png_set_expand_gray_1_2_4_to_8(png);
  }
  png_set_interlace_handling(png);
  png_read_update_info(png, info);
  const std::size_t row_bytes = png_get_rowbytes(png, info);
  const png_uint_32 height = png_get_image_height(png, info);
  if (!plausible_size(row_bytes * height, bytes.size())) png_error(png, kImplausibleSize);
  pixels.resize(row_bytes * height);
  rows.resize(height);
  for (png_uint_32 y = 0; y < height; ++y) rows[y] = pixels.data() + y * row_bytes;
  png_read_image(png, rows.data());
  png_read_end(png, nullptr);
  view = {int(png_get_image_width(png, info)), int(height),   int(png_get_channels(png, info)),
          int(png_get_bit_depth(png, info)),   pixels.data(), row_bytes};
  png_destroy_read_struct(&png, &info, nullptr);
  return true;
}

/// Writes `height` rows into `out`; returns false with `error` set if libpng failed.
bool write_with_libpng(const PngView& image, std::vector<std::uint8_t>& out, ErrorText& error) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, &error, on_error, on_warning);
  if (!png) return false;
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_write_struct(&png, &info);
    return false;
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return false;
  }
  png_set_write_fn(png, &out, append_to_buffer, flush_nothing);
  const int color_type = image.channels == 1   ? PNG_COLOR_TYPE_GRAY
                         : image.channels == 3 ? PNG_COLOR_TYPE_RGB
                                               : PNG_COLOR_TYPE_RGB_ALPHA;
  png_set_IHDR(png, info, png_uint_32(image.width), png_uint_32(image.height), image.bit_depth,
               color_type, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT,
               PNG_FILTER_TYPE_DEFAULT);
  // Speed over size, as OpenCV's writer chooses by default (level 1, run-length matching, the
  // Sub filter): depth and colour frames are written once and read many times, and these files
  // decode fastest too.
  png_set_compression_level(png, 1);
  png_set_compression_strategy(png, 3 /* Z_RLE */);
  png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_SUB);
  png_write_info(png, info);
  for (int y = 0; y < image.height; ++y) {
    png_write_row(png, image.rows + std::size_t(y) * image.stride);
  }
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return true;
}

}  // namespace

void decode_png_with_libpng(const std::vector<std::uint8_t>& bytes,
                            const std::filesystem::path& file, PngView& view) {
  ErrorText error;
  if (!read_with_libpng(bytes, view, error)) {
    throw InputError(file, std::string("corrupt PNG: ") +
                               (error.text[0] ? error.text : "libpng could not start"));
  }
}

std::vector<std::uint8_t> encode_png(const PngView& image, const std::filesystem::path& file) {
  std::vector<std::uint8_t> out;
  ErrorText error;
  if (!write_with_libpng(image, out, error)) {
    throw OutputError(file, std::string("cannot encode the image as PNG: ") + error.text);
  }
  return out;
}

}  // namespace mm::detail
