// Depth and colour images, converted to our own small image types so that no stage header needs
// OpenCV: PNGs of the common layouts through our libdeflate decoder (png_decoder.h, about three
// times faster), everything else through OpenCV's codecs.

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <initializer_list>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "png_decoder.h"

namespace mm {
namespace fs = std::filesystem;

namespace {

std::string describe_type(const cv::Mat& m) {
  static const char* const depth_names[] = {"8-bit unsigned", "8-bit signed",   "16-bit unsigned",
                                            "16-bit signed",  "32-bit integer", "32-bit float",
                                            "64-bit float",   "16-bit float"};
  const int depth = m.depth();
  const std::string depth_name = depth >= 0 && depth < 8 ? depth_names[depth] : "unknown depth";
  return depth_name + " with " + std::to_string(m.channels()) + " channel(s)";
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

/// Throws InputError unless the bytes begin with the signature of one of `accepted` (the formats
/// dataset-format.md allows). cv::imdecode tries every codec OpenCV was built with, and some of
/// them abort the process on malformed input instead of failing (GDCM's DICOM reader asserted on
/// a 129-byte file that fuzzing made, with "DICM" at offset 128): only ours reach it.
void check_signature(const std::vector<std::uint8_t>& bytes, const fs::path& file,
                     std::initializer_list<ImageFormat> accepted) {
  std::string names;
  for (ImageFormat format : accepted) {
    if (format == ImageFormat::kPng &&
        starts_with(bytes, {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'})) {
      return;
    }
    if (format == ImageFormat::kJpeg && starts_with(bytes, {0xff, 0xd8, 0xff})) return;
    names +=
        std::string(names.empty() ? "" : " or ") + (format == ImageFormat::kPng ? "PNG" : "JPEG");
  }
  throw InputError(file, "not a " + names + " image (the file does not start with its signature)");
}

cv::Mat decode_with_opencv(const std::vector<std::uint8_t>& bytes, const fs::path& file,
                           std::initializer_list<ImageFormat> accepted) {
  check_signature(bytes, file, accepted);
  cv::Mat image;
  if (!bytes.empty()) {
    image =
        cv::imdecode(cv::Mat(1, int(bytes.size()), CV_8U, const_cast<std::uint8_t*>(bytes.data())),
                     cv::IMREAD_UNCHANGED);
  }
  if (image.empty()) throw InputError(file, "not a readable image (corrupt or unknown format)");
  return image;
}

/// Big-endian 16-bit samples (PNG's order) to metres.
void png_depth_to_metres(const detail::PngView& png, float to_metres, DepthImage& depth) {
  for (int v = 0; v < png.height; ++v) {
    const std::uint8_t* in = png.rows + std::size_t(v) * png.stride;
    float* out = depth.pixel(0, v);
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

// cv::imwrite picks the codec from the extension, which the temporary name does not have: encode
// in memory, then write the bytes ourselves.
void write_encoded_atomically(const fs::path& file, const cv::Mat& image, const std::string& ext) {
  std::vector<uchar> bytes;
  if (!cv::imencode(ext, image, bytes))
    throw OutputError(file, "cannot encode the image as " + ext);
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
  detail::PngView png;
  if (detail::decode_png(bytes, file, png) && png.bit_depth == 16 && png.channels == 1) {
    DepthImage depth(png.width, png.height);
    png_depth_to_metres(png, to_metres, depth);
    return depth;
  }
  const cv::Mat raw = decode_with_opencv(bytes, file, {ImageFormat::kPng});
  if (raw.type() != CV_16UC1) {
    throw InputError(file,
                     "depth image must be 16-bit single-channel, found " + describe_type(raw));
  }
  DepthImage depth(raw.cols, raw.rows);
  for (int v = 0; v < raw.rows; ++v) {
    const std::uint16_t* row = raw.ptr<std::uint16_t>(v);
    float* out = depth.pixel(0, v);
    // 0 stays 0: "no measurement" must not become a tiny positive depth.
    for (int u = 0; u < raw.cols; ++u) out[u] = static_cast<float>(row[u]) * to_metres;
  }
  return depth;
}

void write_depth_png(const fs::path& file, const DepthImage& depth, double depth_scale) {
  if (!(depth_scale > 0)) throw OutputError(file, "depth_scale must be positive");
  if (depth.empty()) throw OutputError(file, "refusing to write an empty depth image");
  cv::Mat raw(depth.height, depth.width, CV_16UC1);
  for (int v = 0; v < depth.height; ++v) {
    std::uint16_t* row = raw.ptr<std::uint16_t>(v);
    const float* in = depth.pixel(0, v);
    for (int u = 0; u < depth.width; ++u) {
      const double value = std::round(double(in[u]) * depth_scale);
      // NaN and negative depths are not measurements; too far saturates rather than wrapping.
      row[u] = !(value > 0) ? 0 : value >= 65535.0 ? 65535 : static_cast<std::uint16_t>(value);
    }
  }
  write_encoded_atomically(file, raw, ".png");
}

ColorImage read_color_image(const fs::path& file) {
  const std::vector<std::uint8_t> bytes = read_image_file(file);
  detail::PngView png;
  if (detail::decode_png(bytes, file, png) && png.bit_depth == 8) {
    ColorImage image(png.width, png.height);
    png_to_rgb(png, image);
    return image;
  }
  const cv::Mat raw = decode_with_opencv(bytes, file, {ImageFormat::kPng, ImageFormat::kJpeg});
  if (raw.depth() != CV_8U) {
    throw InputError(file, "colour image must be 8-bit, found " + describe_type(raw));
  }
  cv::Mat rgb;
  switch (raw.channels()) {
    case 1:
      cv::cvtColor(raw, rgb, cv::COLOR_GRAY2RGB);
      break;
    case 3:
      cv::cvtColor(raw, rgb, cv::COLOR_BGR2RGB);
      break;
    case 4:
      cv::cvtColor(raw, rgb, cv::COLOR_BGRA2RGB);
      break;
    default:
      throw InputError(file, "colour image has an unsupported layout: " + describe_type(raw));
  }
  ColorImage image(rgb.cols, rgb.rows);
  for (int v = 0; v < rgb.rows; ++v) {
    std::memcpy(image.pixel(0, v), rgb.ptr<std::uint8_t>(v), std::size_t(rgb.cols) * 3);
  }
  return image;
}

void write_color_png(const fs::path& file, const ColorImage& image) {
  if (image.empty()) throw OutputError(file, "refusing to write an empty colour image");
  cv::Mat rgb(image.height, image.width, CV_8UC3);
  for (int v = 0; v < image.height; ++v) {
    std::memcpy(rgb.ptr<std::uint8_t>(v), image.pixel(0, v), std::size_t(image.width) * 3);
  }
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  write_encoded_atomically(file, bgr, ".png");
}

}  // namespace mm
