#include "multimesh/pipeline/trajectory_correction.h"

#include <algorithm>
#include <stdexcept>

namespace mm::pipeline {

TrajectoryCorrection::TrajectoryCorrection(std::vector<NodeCorrection> nodes)
    : nodes_(std::move(nodes)) {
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
  if (stamp <= nodes_.front().stamp) return corrections_.front();
  if (stamp >= nodes_.back().stamp) return corrections_.back();
  // First node strictly after the stamp; the interval is [upper - 1, upper].
  const auto upper =
      std::upper_bound(nodes_.begin(), nodes_.end(), stamp,
                       [](double t, const NodeCorrection& n) { return t < n.stamp; });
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
