#include "multimesh/pipeline/trajectory_correction.h"

#include <algorithm>
#include <stdexcept>

namespace mm::pipeline {

TrajectoryCorrection::TrajectoryCorrection(std::vector<NodeCorrection> nodes,
                                           std::vector<double> segment_starts)
    : nodes_(std::move(nodes)), segment_starts_(std::move(segment_starts)) {
  if (nodes_.empty()) throw std::invalid_argument("TrajectoryCorrection: no nodes");
  for (std::size_t i = 1; i < nodes_.size(); ++i) {
    if (!(nodes_[i].stamp > nodes_[i - 1].stamp)) {
      throw std::invalid_argument("TrajectoryCorrection: node stamps must increase");
    }
  }
  corrections_.reserve(nodes_.size());
  for (const NodeCorrection& n : nodes_) {
    corrections_.push_back(n.T_world_camera * n.T_odom_camera.inverse());
  }
}

Pose TrajectoryCorrection::correction_at(double stamp) const {
  // The nodes of the stamp's segment: [first, last).
  auto first = nodes_.begin(), last = nodes_.end();
  const auto segment = std::upper_bound(segment_starts_.begin(), segment_starts_.end(), stamp);
  const auto node_after = [&](double t) {
    return std::lower_bound(nodes_.begin(), nodes_.end(), t,
                            [](const NodeCorrection& n, double s) { return n.stamp < s; });
  };
  if (segment != segment_starts_.begin()) first = node_after(*(segment - 1));
  if (segment != segment_starts_.end()) last = node_after(*segment);
  if (first == last) {
    // No node in its segment (none is made without one; a stamp outside every segment's nodes):
    // the nearest node in time.
    first = std::min(node_after(stamp), nodes_.end() - 1);
    last = first + 1;
  }
  const auto index = [&](auto it) { return static_cast<std::size_t>(it - nodes_.begin()); };
  if (stamp <= first->stamp) return corrections_[index(first)];
  if (stamp >= (last - 1)->stamp) return corrections_[index(last - 1)];
  // First node strictly after the stamp; the interval is [upper - 1, upper].
  const auto upper = std::upper_bound(
      first, last, stamp, [](double t, const NodeCorrection& n) { return t < n.stamp; });
  const std::size_t j = static_cast<std::size_t>(upper - nodes_.begin());
  const std::size_t i = j - 1;
  const double alpha = (stamp - nodes_[i].stamp) / (nodes_[j].stamp - nodes_[i].stamp);
  return interpolate(corrections_[i], corrections_[j], alpha);
}

Trajectory TrajectoryCorrection::correct(const Trajectory& odometry) const {
  std::vector<StampedPose> out;
  out.reserve(odometry.size());
  for (const StampedPose& p : odometry.poses())
    out.push_back({p.timestamp, correct(p.timestamp, p.pose)});
  return Trajectory(std::move(out));
}

}  // namespace mm::pipeline
