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

/// The camera's turn rate (radians per second) between two stamps of the odometry, or none where
/// the odometry does not cover it. Turning smears a frame's colour, and a rolling shutter's rows
/// and the depth taken apart from the colour disagree most while turning.
std::optional<double> turn_rate(const Trajectory* odometry, double before, double after) {
  if (odometry == nullptr || !(after > before)) return std::nullopt;
  const std::optional<Pose> a = odometry->at(before), b = odometry->at(after);
  if (!a || !b) return std::nullopt;
  return Eigen::AngleAxisd((a->inverse() * *b).linear()).angle() / (after - before);
}

/// Indices into depth.txt of the keyframes: one per `interval_s` of the recording and, with
/// odometry, only where the camera moved since the last one; frames without an associated colour
/// image are passed over. With odometry, each interval's keyframe is its slowest-turning frame
/// that passes the motion test: the sharpest and most self-consistent view of that stretch.
/// Without, its first frame.
std::vector<std::size_t> pick_keyframes(const std::vector<ImageEntry>& depth,
                                        const std::vector<std::optional<std::size_t>>& color,
                                        const Trajectory* odometry, const KeyframeOptions& o) {
  std::vector<std::size_t> picked;
  auto rate_of = [&](std::size_t i) {
    const double before = depth[i > 0 ? i - 1 : i].timestamp;
    const double after = depth[i + 1 < depth.size() ? i + 1 : i].timestamp;
    return turn_rate(odometry, before, after);
  };
  auto is_candidate = [&](std::size_t i) {
    if (!color[i]) return false;
    if (picked.empty()) return true;
    return moved_enough(odometry, depth[picked.back()].timestamp, depth[i].timestamp, o);
  };
  std::size_t i = 0;
  while (i < depth.size()) {
    // The interval [start, start + interval_s) of the frames from i on.
    const double start = depth[i].timestamp;
    std::optional<std::size_t> best;
    std::optional<double> best_rate;
    for (; i < depth.size() && depth[i].timestamp - start < o.interval_s; ++i) {
      if (!is_candidate(i)) continue;
      const std::optional<double> rate = rate_of(i);
      if (!best || (rate && (!best_rate || *rate < *best_rate))) best = i, best_rate = rate;
      if (!rate) break;  // no odometry here: the first candidate, as without odometry
    }
    if (best) picked.push_back(*best);
    while (i < depth.size() && depth[i].timestamp - start < o.interval_s) ++i;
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
