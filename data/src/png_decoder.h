#pragma once
// The image codecs behind io.h's image readers and writers.
// - decode_png: our decoder for the common layouts of RGB-D recordings (non-interlaced 8- or
//   16-bit grey, grey + alpha, RGB, RGBA), inflating with libdeflate. libpng over zlib's streaming
//   inflate took 3.6 ms of CPU for one 640 x 480 16-bit depth image of 7-Scenes; this decoder
//   about a third of that, and depth decoding was as costly as fusing the frame.
// - decode_png_with_libpng: every other PNG (palette, interlaced, 1-, 2- and 4-bit grey);
//   encode_png: every PNG we write (libpng_codec.cpp).
// - decode_jpeg: JPEG colour frames through libjpeg-turbo (jpeg_decoder.cpp).
// OpenCV's image codecs are not used: they load 140 shared libraries (GDAL and its dependencies
// among them) into every process, 0.2 s of start-up for each command.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <vector>

#include "multimesh/data/image.h"

namespace mm::detail {

/// Decoded rows, unfiltered, as the file stores them (16-bit samples big-endian). Row y's
/// width * channels * bit_depth / 8 bytes start at rows + y * stride.
struct PngView {
  int width = 0, height = 0;
  int channels = 0;  ///< 1 grey, 2 grey + alpha, 3 RGB, 4 RGBA
  int bit_depth = 0;
  const std::uint8_t* rows = nullptr;
  std::size_t stride = 0;
};

/// Whether `decoded` bytes can come from `compressed` bytes of zlib data (deflate expands at most
/// about 1032 to 1): a header may claim any size, and a 100-byte file must not make the decoder
/// allocate gigabytes.
inline bool plausible_size(std::size_t decoded, std::size_t compressed) {
  return decoded <= 1032 * compressed + (1 << 16);
}
inline constexpr const char* kImplausibleSize =
    "the header's image size cannot come from a file this small";

/// The bytes of a file (throws InputError if it cannot be read).
std::vector<std::uint8_t> read_file_bytes(const std::filesystem::path& file);

/// Whether `bytes` start with the PNG signature.
bool is_png(const std::vector<std::uint8_t>& bytes);

/// Decodes the PNG in `bytes` into `view` (memory owned by this thread, valid until its next
/// call) and returns true, or returns false for a PNG this decoder does not handle. Throws
/// InputError naming `file` for a corrupt one: truncated, a chunk's CRC or the zlib stream's
/// checksum wrong, data of the wrong length, an unknown row filter.
bool decode_png(const std::vector<std::uint8_t>& bytes, const std::filesystem::path& file,
                PngView& view);

/// Decodes any PNG into `view` (memory owned by this thread, valid until its next call), palette
/// images expanded to RGB and samples below 8 bits to 8; tRNS transparency is ignored. Throws
/// InputError naming `file` for a corrupt one.
void decode_png_with_libpng(const std::vector<std::uint8_t>& bytes,
                            const std::filesystem::path& file, PngView& view);

/// A PNG of `image` (1, 3 or 4 channels of 8 or 16 bits; 16-bit samples big-endian, as PngView
/// holds them). Throws OutputError naming `file` if libpng fails.
std::vector<std::uint8_t> encode_png(const PngView& image, const std::filesystem::path& file);

/// A JPEG decoded to RGB (grey expanded). Throws InputError naming `file` for a corrupt,
/// truncated or CMYK one.
ColorImage decode_jpeg(const std::vector<std::uint8_t>& bytes, const std::filesystem::path& file);

}  // namespace mm::detail
