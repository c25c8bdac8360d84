#include "multimesh/data/trajectory.h"

#include <algorithm>

namespace mm {

std::optional<Pose> Trajectory::at(double t) const {
  // Written as a negated "inside" test so that a NaN time is rejected too: with `t < front || t >
  // back` a NaN passed, lower_bound returned begin() and `upper - 1` read before the vector.
  if (poses_.empty() || !(t >= poses_.front().timestamp && t <= poses_.back().timestamp)) {
    return std::nullopt;
  }
  // First entry with timestamp >= t; the entry before it brackets t from below.
  auto upper =
      std::lower_bound(poses_.begin(), poses_.end(), t,
                       [](const StampedPose& p, double time) { return p.timestamp < time; });
  if (upper->timestamp == t) return upper->pose;
  const StampedPose& after = *upper;
  const StampedPose& before = *(upper - 1);
  const double gap = after.timestamp - before.timestamp;
  if (gap > kMaxInterpolationGap) return std::nullopt;
  if (std::binary_search(segment_starts_.begin(), segment_starts_.end(), after.timestamp)) {
    return std::nullopt;  // `after` starts a segment: the poses on either side are unrelated
  }
  return interpolate(before.pose, after.pose, (t - before.timestamp) / gap);
}

}  // namespace mm
