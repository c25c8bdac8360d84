#pragma once
// Keyframes for loop-closure detection: a robot's frames thinned in time, each with its depth and
// ORB features (Rublee et al., 2011) that have a depth. A function of that robot's recording alone,
// so that each robot can extract its own in its own process.

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "multimesh/data/camera.h"
#include "multimesh/data/dataset.h"
#include "multimesh/data/image.h"
#include "multimesh/data/trajectory.h"

namespace mm::loops {

/// A 256-bit binary descriptor (ORB's rBRIEF).
using BinaryDescriptor = std::array<std::uint8_t, 32>;

struct KeyframeOptions {
  /// Keyframes are at least this many seconds apart: at 30 Hz, one frame in ten.
  double interval_s = 0.33;
  /// With odometry, a keyframe also needs this much motion since the last one (metres or
  /// degrees), so a robot standing still does not fill the database with one view.
  double min_translation_m = 0.05;
  double min_rotation_deg = 5.0;
  int max_features = 1000;   ///< ORB keypoints detected per keyframe (those with a depth are kept)
  double min_depth_m = 0.2;  ///< features and registration use depths in this range only
  double max_depth_m = 5.0;
  /// Throws InputError naming the first option out of range.
  void check() const;
};

struct Keyframe {
  std::size_t frame = 0;  ///< index in the robot's depth.txt
  double stamp = 0;       ///< depth timestamp, seconds
  PinholeCamera camera;   ///< of the depth image
  DepthImage depth;       ///< metres, 0 = none (depths outside the options' range removed)
  /// Per feature: its pixel in the depth image, its point in the camera frame, its descriptor.
  std::vector<Eigen::Vector2f> pixels;
  std::vector<Eigen::Vector3f> points;
  std::vector<BinaryDescriptor> descriptors;
};

struct RobotKeyframes {
  std::string robot_id;
  std::vector<Keyframe> keyframes;
  std::size_t frames = 0;  ///< depth frames in the recording
  /// Depth stamps where the robot's odometry starts again after a break it did not bridge: two
  /// keyframes on either side of one are not neighbours along the path, however close in time
  /// (no odometry joins them), and may close a loop (LoopOptions::min_time_gap_s).
  std::vector<double> segment_starts;
  /// The segment of a stamp: how many segment starts are at or before it.
  std::size_t segment_of(double stamp) const;
};

/// One keyframe from images already in memory: depths outside the options' range are removed and
/// the features of `color` (any size: its pixels are scaled onto the depth image) with a depth
/// kept. Throws std::invalid_argument for a depth image of another size than its camera.
Keyframe make_keyframe(std::size_t frame, double stamp, const PinholeCamera& camera,
                       DepthImage depth, const ColorImage& color, const KeyframeOptions& options);

/// Picks keyframes in time (and motion, when `odometry`, the robot's own trajectory, is given:
/// a hint, never required; with it each keyframe is the slowest-turning frame of the interval
/// after the first one the spacing allows) and extracts their features. Frames without a colour
/// image within 20 ms are passed over. Throws InputError naming the robot if its recording has no
/// colour images, and naming the file for an unreadable image. Shows progress (frames read).
RobotKeyframes extract_keyframes(const RobotRecording& robot, const Trajectory* odometry,
                                 const KeyframeOptions& options);

}  // namespace mm::loops
