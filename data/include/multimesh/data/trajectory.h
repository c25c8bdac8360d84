#pragma once
// A TUM trajectory: time-stamped camera poses T_ref_camera.

#include <optional>
#include <vector>

#include "multimesh/data/pose.h"

namespace mm {

struct StampedPose {
  double timestamp = 0;
  Pose pose = Pose::Identity();
};

class Trajectory {
 public:
  /// Longest gap between two entries across which a pose is still interpolated (dataset-format.md).
  static constexpr double kMaxInterpolationGap = 0.5;

  Trajectory() = default;
  /// Entries must be sorted by strictly increasing timestamp (the reader checks this).
  explicit Trajectory(std::vector<StampedPose> poses) : poses_(std::move(poses)) {}

  /// Pose at time t: linear in translation, slerp in rotation between the two nearest entries.
  /// Empty if t is outside the time span, in a gap longer than kMaxInterpolationGap, or between
  /// the two entries on either side of a segment start.
  std::optional<Pose> at(double t) const;

  /// Stamps of entries where the trajectory starts again unrelated to what came before (an
  /// odometry that lost track): nothing is interpolated across them. Sorted; each the stamp of an
  /// entry.
  void set_segment_starts(std::vector<double> starts) { segment_starts_ = std::move(starts); }
  const std::vector<double>& segment_starts() const { return segment_starts_; }

  const std::vector<StampedPose>& poses() const { return poses_; }
  std::vector<StampedPose>& poses() { return poses_; }
  std::size_t size() const { return poses_.size(); }
  bool empty() const { return poses_.empty(); }

 private:
  std::vector<StampedPose> poses_;
  std::vector<double> segment_starts_;
};

}  // namespace mm
