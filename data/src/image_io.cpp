// Depth and colour images, converted to our own small image types so that no stage header needs
// an image library: PNGs of the common layouts through our libdeflate decoder (png_decoder.h,
// about three times faster than libpng), other PNGs and all writing through libpng, JPEGs through
// libjpeg-turbo.

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <initializer_list>
#include <string>
#include <vector>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "png_decoder.h"

namespace mm {
namespace fs = std::filesystem;

namespace {

std::string describe_layout(const detail::PngView& png) {
  return std::to_string(png.bit_depth) + "-bit unsigned with " + std::to_string(png.channels) +
         " channel(s)";
}

// A missing file and a corrupt one get different messages.
std::vector<std::uint8_t> read_image_file(const fs::path& file) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) throw InputError(file, "image file not found");
  return detail::read_file_bytes(file);
}

enum class ImageFormat { kPng, kJpeg };

bool starts_with(const std::vector<std::uint8_t>& bytes,
                 std::initializer_list<std::uint8_t> magic) {
  return bytes.size() >= magic.size() && std::equal(magic.begin(), magic.end(), bytes.begin());
}

/// The format of `bytes` among `accepted` (those dataset-format.md allows there), from its
/// signature; throws InputError naming them if it is none of them.
ImageFormat format_of(const std::vector<std::uint8_t>& bytes, const fs::path& file,
                      std::initializer_list<ImageFormat> accepted) {
  std::string names;
  for (ImageFormat format : accepted) {
    if (format == ImageFormat::kPng &&
        starts_with(bytes, {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'})) {
      return format;
    }
    if (format == ImageFormat::kJpeg && starts_with(bytes, {0xff, 0xd8, 0xff})) return format;
    names +=
        std::string(names.empty() ? "" : " or ") + (format == ImageFormat::kPng ? "PNG" : "JPEG");
  }
  throw InputError(file, "not a " + names + " image (the file does not start with its signature)");
}

/// Any PNG's rows: ours for the common layouts, libpng for the rest.
detail::PngView decode_any_png(const std::vector<std::uint8_t>& bytes, const fs::path& file) {
  detail::PngView png;
  if (!detail::decode_png(bytes, file, png)) detail::decode_png_with_libpng(bytes, file, png);
  return png;
}

/// Big-endian 16-bit samples (PNG's order) to metres.
void png_depth_to_metres(const detail::PngView& png, float to_metres, DepthImage& depth) {
  for (int v = 0; v < png.height; ++v) {
    const std::uint8_t* in = png.rows + std::size_t(v) * png.stride;
    float* out = depth.pixel(0, v);
    // 0 stays 0: "no measurement" must not become a tiny positive depth.
    for (int u = 0; u < png.width; ++u) {
      out[u] = float(std::uint16_t(in[2 * u] << 8 | in[2 * u + 1])) * to_metres;
    }
  }
}

/// 8-bit grey, grey + alpha, RGB or RGBA rows to RGB.
void png_to_rgb(const detail::PngView& png, ColorImage& image) {
  for (int v = 0; v < png.height; ++v) {
    const std::uint8_t* in = png.rows + std::size_t(v) * png.stride;
    std::uint8_t* out = image.pixel(0, v);
    if (png.channels == 3) {
      std::memcpy(out, in, std::size_t(png.width) * 3);
      continue;
    }
    for (int u = 0; u < png.width; ++u, in += png.channels, out += 3) {
      const bool grey = png.channels < 3;
      out[0] = in[0];
      out[1] = in[grey ? 0 : 1];
      out[2] = in[grey ? 0 : 2];
    }
  }
}

void write_png_atomically(const fs::path& file, const detail::PngView& image) {
  const std::vector<std::uint8_t> bytes = detail::encode_png(image, file);
  write_file_atomically(file, [&](const fs::path& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    out.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
    out.close();
    if (!out) throw OutputError(file, "write failed (disk full or no permission?)");
  });
}

}  // namespace

DepthImage read_depth_png(const fs::path& file, double depth_scale) {
  if (!(depth_scale > 0)) throw InputError(file, "depth_scale must be positive");
  const float to_metres = static_cast<float>(1.0 / depth_scale);
  const std::vector<std::uint8_t> bytes = read_image_file(file);
  format_of(bytes, file, {ImageFormat::kPng});
  const detail::PngView png = decode_any_png(bytes, file);
  if (png.bit_depth != 16 || png.channels != 1) {
    throw InputError(file,
                     "depth image must be 16-bit single-channel, found " + describe_layout(png));
  }
  DepthImage depth = DepthImage::uninitialized(png.width, png.height);
  png_depth_to_metres(png, to_metres, depth);
  return depth;
}

void write_depth_png(const fs::path& file, const DepthImage& depth, double depth_scale) {
  if (!(depth_scale > 0)) throw OutputError(file, "depth_scale must be positive");
  if (depth.empty()) throw OutputError(file, "refusing to write an empty depth image");
  std::vector<std::uint8_t> raw(depth.data.size() * 2);
  for (std::size_t i = 0; i < depth.data.size(); ++i) {
    const double value = std::round(double(depth.data[i]) * depth_scale);
    // NaN and negative depths are not measurements; too far saturates rather than wrapping.
    const std::uint16_t sample = !(value > 0)       ? 0
                                 : value >= 65535.0 ? 65535
                                                    : static_cast<std::uint16_t>(value);
    raw[2 * i] = std::uint8_t(sample >> 8);
    raw[2 * i + 1] = std::uint8_t(sample & 0xff);
  }
  write_png_atomically(
      file, {depth.width, depth.height, 1, 16, raw.data(), std::size_t(depth.width) * 2});
}

ColorImage read_color_image(const fs::path& file) {
  const std::vector<std::uint8_t> bytes = read_image_file(file);
  if (format_of(bytes, file, {ImageFormat::kPng, ImageFormat::kJpeg}) == ImageFormat::kJpeg) {
    return detail::decode_jpeg(bytes, file);
  }
  const detail::PngView png = decode_any_png(bytes, file);
  if (png.bit_depth != 8) {
    throw InputError(file, "colour image must be 8-bit, found " + describe_layout(png));
  }
  ColorImage image = ColorImage::uninitialized(png.width, png.height);
  png_to_rgb(png, image);
  return image;
}

void write_color_png(const fs::path& file, const ColorImage& image) {
  if (image.empty()) throw OutputError(file, "refusing to write an empty colour image");
  write_png_atomically(
      file, {image.width, image.height, 3, 8, image.data.data(), std::size_t(image.width) * 3});
}

}  // namespace mm
