#pragma once
// A PNG decoder for the common layouts of RGB-D recordings (non-interlaced 8- or 16-bit grey,
// grey + alpha, RGB, RGBA), inflating with libdeflate. OpenCV's PNG path (libpng over zlib's
// streaming inflate) took 3.6 ms of CPU for one 640 x 480 16-bit depth image of 7-Scenes; this
// decoder about a third of that, and depth decoding was as costly as fusing the frame (issue 14).
// Other PNGs (palette, interlaced, other bit depths) are left to OpenCV.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <vector>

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

}  // namespace mm::detail
