// PNG decoding with libdeflate (png_decoder.h): the chunks are walked and checked (CRC-32), the
// image data inflated in one call into a buffer of the exact size the header implies, and the
// rows unfiltered in place (PNG specification, section 9: filter types 0-4).

#include "png_decoder.h"

#include <libdeflate.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

#include "multimesh/data/error.h"

namespace mm::detail {
namespace {

constexpr std::uint8_t kSignature[8] = {137, 80, 78, 71, 13, 10, 26, 10};

std::uint32_t big_endian_32(const std::uint8_t* p) {
  return std::uint32_t(p[0]) << 24 | std::uint32_t(p[1]) << 16 | std::uint32_t(p[2]) << 8 | p[3];
}

struct DecompressorDeleter {
  void operator()(libdeflate_decompressor* d) const { libdeflate_free_decompressor(d); }
};

/// One per thread: libdeflate's decompressor is not shareable, and making one costs an allocation.
libdeflate_decompressor& thread_decompressor() {
  thread_local std::unique_ptr<libdeflate_decompressor, DecompressorDeleter> decompressor(
      libdeflate_alloc_decompressor());
  if (!decompressor) throw std::bad_alloc();
  return *decompressor;
}

struct Header {
  std::uint32_t width = 0, height = 0;
  int bit_depth = 0, color_type = 0, interlace = 0;
};

int channels_of(int color_type) {
  switch (color_type) {
    case 0:
      return 1;
    case 2:
      return 3;
    case 4:
      return 2;
    case 6:
      return 4;
    default:
      return 0;  // 3 (palette) is left to OpenCV
  }
}

/// PNG's Paeth predictor: whichever of left, up and up-left is nearest to left + up - up-left
/// (ties in that order). Written with selects rather than branches: the choice is data-dependent
/// and unpredictable, and Paeth rows are most of a depth image.
std::uint8_t paeth(int a, int b, int c) {
  const int pa = std::abs(b - c), pb = std::abs(a - c), pc = std::abs(a + b - 2 * c);
  const int b_or_c = pb <= pc ? b : c;
  return std::uint8_t(pa <= std::min(pb, pc) ? a : b_or_c);
}

/// Undoes one row's filter in place; `up` is the previous row, already unfiltered (zeros for the
/// first row); `bpp` is the bytes per pixel (at least 1), the distance to the "left" byte. The
/// generic form, for a pixel size unfilter_row has no specialisation for.
bool unfilter_row_any(std::uint8_t filter, std::uint8_t* row, const std::uint8_t* up, std::size_t n,
                      std::size_t bpp) {
  switch (filter) {
    case 0:
      return true;
    case 1:
      for (std::size_t i = bpp; i < n; ++i) row[i] = std::uint8_t(row[i] + row[i - bpp]);
      return true;
    case 2:
      for (std::size_t i = 0; i < n; ++i) row[i] = std::uint8_t(row[i] + up[i]);
      return true;
    case 3:
      for (std::size_t i = 0; i < bpp; ++i) row[i] = std::uint8_t(row[i] + (up[i] >> 1));
      for (std::size_t i = bpp; i < n; ++i) {
        row[i] = std::uint8_t(row[i] + ((int(row[i - bpp]) + int(up[i])) >> 1));
      }
      return true;
    case 4:
      for (std::size_t i = 0; i < bpp; ++i) row[i] = std::uint8_t(row[i] + up[i]);
      for (std::size_t i = bpp; i < n; ++i) {
        row[i] = std::uint8_t(row[i] + paeth(row[i - bpp], up[i], up[i - bpp]));
      }
      return true;
    default:
      return false;
  }
}

/// unfilter_row_any for pixels of kBpp bytes (n a multiple of it), with the left and up-left
/// pixels carried in registers: the generic loop reads back the byte it stored kBpp bytes
/// earlier, and that store-to-load round trip, not the arithmetic, set its pace. Before the
/// first pixel, left and up-left are zero, as the specification has it.
template <std::size_t kBpp>
bool unfilter_row_of(std::uint8_t filter, std::uint8_t* row, const std::uint8_t* up,
                     std::size_t n) {
  std::uint8_t left[kBpp] = {}, up_left[kBpp] = {};
  switch (filter) {
    case 1:
      for (std::size_t i = 0; i < n; i += kBpp) {
        for (std::size_t k = 0; k < kBpp; ++k)
          row[i + k] = left[k] = std::uint8_t(row[i + k] + left[k]);
      }
      return true;
    case 3:
      for (std::size_t i = 0; i < n; i += kBpp) {
        for (std::size_t k = 0; k < kBpp; ++k) {
          row[i + k] = left[k] = std::uint8_t(row[i + k] + ((int(left[k]) + int(up[i + k])) >> 1));
        }
      }
      return true;
    case 4:
      for (std::size_t i = 0; i < n; i += kBpp) {
        for (std::size_t k = 0; k < kBpp; ++k) {
          const std::uint8_t b = up[i + k];
          row[i + k] = left[k] = std::uint8_t(row[i + k] + paeth(left[k], b, up_left[k]));
          up_left[k] = b;
        }
      }
      return true;
    default:
      return unfilter_row_any(filter, row, up, n, kBpp);
  }
}

/// Undoes one row's filter in place (PNG specification, section 9); false for an unknown filter.
/// 16-bit grey (depth) rows have their own loop: on close-range 640 x 480 depth (Sub rows) a
/// decode took 1.55 ms instead of 1.95; for RGB rows (3 bytes a pixel) the same loop was 4 %
/// slower than the generic one, and on 7-Scenes' Paeth-filtered depth it made no difference.
bool unfilter_row(std::uint8_t filter, std::uint8_t* row, const std::uint8_t* up, std::size_t n,
                  std::size_t bpp) {
  if (bpp == 2) return unfilter_row_of<2>(filter, row, up, n);
  return unfilter_row_any(filter, row, up, n, bpp);
}

/// Walks the chunks after the signature: the header into `header`, the image data appended to
/// `data`. Returns false when the image is not one this decoder handles.
bool read_chunks(const std::vector<std::uint8_t>& bytes, const std::filesystem::path& file,
                 Header& header, std::vector<std::uint8_t>& data) {
  std::size_t at = sizeof kSignature;
  bool have_header = false;
  for (;;) {
    if (bytes.size() - at < 12) throw InputError(file, "corrupt PNG: truncated (no IEND chunk)");
    const std::uint32_t length = big_endian_32(&bytes[at]);
    if (length > bytes.size() - at - 12) throw InputError(file, "corrupt PNG: truncated chunk");
    const std::uint8_t* type = &bytes[at + 4];
    const std::uint8_t* body = type + 4;
    if (libdeflate_crc32(0, type, length + 4) != big_endian_32(body + length)) {
      throw InputError(file, "corrupt PNG: CRC mismatch in a " +
                                 std::string(reinterpret_cast<const char*>(type), 4) + " chunk");
    }
    at += 12 + length;
    if (!std::memcmp(type, "IHDR", 4) && length == 13) {
      header.width = big_endian_32(body);
      header.height = big_endian_32(body + 4);
      header.bit_depth = body[8];
      header.color_type = body[9];
      header.interlace = body[12];
      have_header = true;
    } else if (!std::memcmp(type, "IDAT", 4)) {
      data.insert(data.end(), body, body + length);
    } else if (!std::memcmp(type, "IEND", 4)) {
      return have_header;
    }
  }
}

}  // namespace

std::vector<std::uint8_t> read_file_bytes(const std::filesystem::path& file) {
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> f(std::fopen(file.c_str(), "rb"), &std::fclose);
  if (!f) throw InputError(file, "cannot open the image file");
  std::vector<std::uint8_t> bytes;
  // One read of the whole file when its size is known (a regular file), else chunk by chunk.
  if (std::fseek(f.get(), 0, SEEK_END) == 0) {
    const long size = std::ftell(f.get());
    if (size > 0) bytes.resize(std::size_t(size));
    std::rewind(f.get());
  }
  // One byte more than the size asked for, so that the read that fills it ends at the end of file.
  bytes.resize(bytes.size() + 1);
  std::size_t filled = 0;
  for (;;) {
    const std::size_t asked = bytes.size() - filled;
    const std::size_t got = std::fread(bytes.data() + filled, 1, asked, f.get());
    filled += got;
    if (got < asked) break;
    bytes.resize(bytes.size() + (1 << 16));
  }
  if (std::ferror(f.get())) throw InputError(file, "cannot read the image file");
  bytes.resize(filled);
  return bytes;
}

bool is_png(const std::vector<std::uint8_t>& bytes) {
  return bytes.size() >= sizeof kSignature && !std::memcmp(bytes.data(), kSignature, 8);
}

bool decode_png(const std::vector<std::uint8_t>& bytes, const std::filesystem::path& file,
                PngView& view) {
  if (!is_png(bytes)) return false;
  thread_local std::vector<std::uint8_t> data, pixels, zeros;
  data.clear();
  Header h;
  if (!read_chunks(bytes, file, h, data)) return false;
  const int channels = channels_of(h.color_type);
  if (channels == 0 || h.interlace != 0 || (h.bit_depth != 8 && h.bit_depth != 16) ||
      h.width == 0 || h.height == 0 || h.width > 65535 || h.height > 65535) {
    return false;
  }
  const std::size_t bpp = std::size_t(channels) * std::size_t(h.bit_depth / 8);
  const std::size_t row_bytes = bpp * h.width, stride = row_bytes + 1;
  if (!plausible_size(stride * h.height, data.size())) {
    throw InputError(file, std::string("corrupt PNG: ") + kImplausibleSize);
  }
  pixels.resize(stride * h.height);
  std::size_t produced = 0;
  const libdeflate_result result = libdeflate_zlib_decompress(
      &thread_decompressor(), data.data(), data.size(), pixels.data(), pixels.size(), &produced);
  if (result != LIBDEFLATE_SUCCESS || produced != pixels.size()) {
    throw InputError(file, "corrupt PNG: the image data does not inflate to " +
                               std::to_string(h.width) + " x " + std::to_string(h.height) +
                               " pixels");
  }
  zeros.assign(row_bytes, 0);
  for (std::uint32_t y = 0; y < h.height; ++y) {
    std::uint8_t* row = &pixels[y * stride];
    const std::uint8_t* up = y == 0 ? zeros.data() : row - stride + 1;
    if (!unfilter_row(row[0], row + 1, up, row_bytes, bpp)) {
      throw InputError(file, "corrupt PNG: unknown filter type " + std::to_string(row[0]) +
                                 " in row " + std::to_string(y));
    }
  }
  view = {int(h.width), int(h.height), channels, h.bit_depth, pixels.data() + 1, stride};
  return true;
}

}  // namespace mm::detail
