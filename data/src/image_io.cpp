// Depth and colour images through OpenCV's codecs, converted to our own small image types so that
// no stage header needs OpenCV.

#include <cmath>
#include <cstring>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"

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

// imread returns an empty matrix for both a missing file and a corrupt one; tell the user which.
cv::Mat read_image_unchanged(const fs::path& file) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) throw InputError(file, "image file not found");
  cv::Mat image = cv::imread(file.string(), cv::IMREAD_UNCHANGED);
  if (image.empty()) throw InputError(file, "not a readable image (corrupt or unknown format)");
  return image;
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
  const cv::Mat raw = read_image_unchanged(file);
  if (raw.type() != CV_16UC1) {
    throw InputError(file,
                     "depth image must be 16-bit single-channel, found " + describe_type(raw));
  }
  DepthImage depth(raw.cols, raw.rows);
  const float to_metres = static_cast<float>(1.0 / depth_scale);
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
  const cv::Mat raw = read_image_unchanged(file);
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
