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
  /// Empty if t is outside the time span or in a gap longer than kMaxInterpolationGap.
  std::optional<Pose> at(double t) const;

  const std::vector<StampedPose>& poses() const { return poses_; }
  std::vector<StampedPose>& poses() { return poses_; }
  std::size_t size() const { return poses_.size(); }
  bool empty() const { return poses_.empty(); }

 private:
  std::vector<StampedPose> poses_;
};

}  // namespace mm
