#include "multimesh/loops/keyframes.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <optional>
#include <stdexcept>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/progress.h"
#include "multimesh/data/sequence.h"
#include "multimesh/data/undistortion.h"
#include "orb_features.h"

namespace mm::loops {
namespace fs = std::filesystem;

namespace {

/// True when the odometry says the camera moved enough since the last keyframe (or says nothing:
/// poses are a hint, and a frame the odometry does not cover is not held back by it).
bool moved_enough(const Trajectory* odometry, double last_stamp, double stamp,
                  const KeyframeOptions& o) {
  if (odometry == nullptr) return true;
  const std::optional<Pose> last = odometry->at(last_stamp), now = odometry->at(stamp);
  if (!last || !now) return true;
  const Pose step = last->inverse() * *now;
  const double degrees = Eigen::AngleAxisd(step.linear()).angle() * 180.0 / M_PI;
  return step.translation().norm() >= o.min_translation_m || degrees >= o.min_rotation_deg;
}

/// Indices into depth.txt of the keyframes: spaced by `interval_s` and, with odometry, by motion;
/// frames without an associated colour image are passed over.
std::vector<std::size_t> pick_keyframes(const std::vector<ImageEntry>& depth,
                                        const std::vector<std::optional<std::size_t>>& color,
                                        const Trajectory* odometry, const KeyframeOptions& o) {
  std::vector<std::size_t> picked;
  for (std::size_t i = 0; i < depth.size(); ++i) {
    if (!color[i]) continue;
    if (!picked.empty()) {
      const double last = depth[picked.back()].timestamp;
      if (depth[i].timestamp - last < o.interval_s) continue;
      if (!moved_enough(odometry, last, depth[i].timestamp, o)) continue;
    }
    picked.push_back(i);
  }
  return picked;
}

void clip_depth(DepthImage& depth, const KeyframeOptions& o) {
  for (float& z : depth.data) {
    if (z < o.min_depth_m || z > o.max_depth_m) z = 0;
  }
}

}  // namespace

Keyframe make_keyframe(std::size_t frame, double stamp, const PinholeCamera& camera,
                       DepthImage depth, const ColorImage& color, const KeyframeOptions& options) {
  if (depth.width != camera.width || depth.height != camera.height) {
    throw std::invalid_argument("make_keyframe: the depth image is " + std::to_string(depth.width) +
                                "x" + std::to_string(depth.height) + ", its camera " +
                                std::to_string(camera.width) + "x" + std::to_string(camera.height));
  }
  Keyframe k;
  k.frame = frame;
  k.stamp = stamp;
  k.camera = camera;
  k.depth = std::move(depth);
  clip_depth(k.depth, options);
  extract_features(color, options, k);
  return k;
}

std::size_t RobotKeyframes::segment_of(double stamp) const {
  return std::size_t(std::upper_bound(segment_starts.begin(), segment_starts.end(), stamp) -
                     segment_starts.begin());
}

RobotKeyframes extract_keyframes(const RobotRecording& robot, const Trajectory* odometry,
                                 const KeyframeOptions& options) {
  options.check();
  const std::vector<ImageEntry> depth = read_image_list(robot.sequence_dir / "depth.txt");
  const fs::path rgb_list = robot.sequence_dir / "rgb.txt";
  std::error_code ec;
  if (!fs::exists(rgb_list, ec)) {
    throw InputError(rgb_list, "robot " + robot.id +
                                   " has no colour images: loop detection needs them for "
                                   "its features");
  }
  const std::vector<ImageEntry> color = read_image_list(rgb_list);
  const std::vector<std::optional<std::size_t>> color_of_depth = associate(depth, color);

  RobotKeyframes out;
  out.robot_id = robot.id;
  out.frames = depth.size();
  const std::vector<std::size_t> picked = pick_keyframes(depth, color_of_depth, odometry, options);
  Progress progress("keyframes " + robot.id, picked.size(), "keyframes");
  for (std::size_t i : picked) {
    const fs::path depth_file = robot.sequence_dir / depth[i].relative_path;
    DepthImage image = read_depth_frame(robot, depth[i].relative_path);
    if (image.width != robot.camera.width || image.height != robot.camera.height) {
      throw InputError(depth_file, "depth image is " + std::to_string(image.width) + "x" +
                                       std::to_string(image.height) + ", the camera " +
                                       std::to_string(robot.camera.width) + "x" +
                                       std::to_string(robot.camera.height));
    }
    const ColorImage colour = read_color_frame(robot, color[*color_of_depth[i]].relative_path);
    out.keyframes.push_back(
        make_keyframe(i, depth[i].timestamp, robot.camera, std::move(image), colour, options));
    progress.advance();
  }
  progress.finish();
  return out;
}

}  // namespace mm::loops
