#include "orb_features.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>

namespace mm::loops {
namespace {

/// The depth under a feature if the 3 x 3 pixels around it are one surface: a corner on an object's
/// silhouette has two depths, and whichever were taken would often be the wrong one (7-Scenes'
/// colour is not even registered to its depth).
float surface_depth(const DepthImage& depth, int u, int v) {
  const float centre = depth.at(u, v);
  if (centre <= 0) return 0;
  for (int y = std::max(v - 1, 0); y <= std::min(v + 1, depth.height - 1); ++y) {
    for (int x = std::max(u - 1, 0); x <= std::min(u + 1, depth.width - 1); ++x) {
      const float z = depth.at(x, y);
      if (z <= 0 || std::abs(z - centre) > 0.03f * centre) return 0;
    }
  }
  return centre;
}

cv::Mat grey_of(const ColorImage& color) {
  const cv::Mat rgb(color.height, color.width, CV_8UC3,
                    const_cast<std::uint8_t*>(color.data.data()));
  cv::Mat grey;
  cv::cvtColor(rgb, grey, cv::COLOR_RGB2GRAY);
  return grey;
}

}  // namespace

void extract_features(const ColorImage& color, const KeyframeOptions& options, Keyframe& keyframe) {
  cv::Ptr<cv::ORB> orb = cv::ORB::create(options.max_features);
  std::vector<cv::KeyPoint> keypoints;
  cv::Mat descriptors;
  orb->detectAndCompute(grey_of(color), cv::noArray(), keypoints, descriptors);
  const DepthImage& depth = keyframe.depth;
  const double sx = double(depth.width) / color.width, sy = double(depth.height) / color.height;
  for (std::size_t k = 0; k < keypoints.size(); ++k) {
    const double u = keypoints[k].pt.x * sx, v = keypoints[k].pt.y * sy;
    const int iu = int(std::lround(u)), iv = int(std::lround(v));
    if (iu < 0 || iv < 0 || iu >= depth.width || iv >= depth.height) continue;
    const float z = surface_depth(depth, iu, iv);
    if (z <= 0) continue;
    keyframe.pixels.emplace_back(float(u), float(v));
    keyframe.points.push_back(keyframe.camera.unproject(u, v, z).cast<float>());
    BinaryDescriptor d;
    std::memcpy(d.data(), descriptors.ptr<std::uint8_t>(int(k)), d.size());
    keyframe.descriptors.push_back(d);
  }
}

}  // namespace mm::loops
