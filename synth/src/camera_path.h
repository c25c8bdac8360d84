#pragma once
// Camera orientation from a heading and frame time stamps, for the synthetic trajectories.

#include <cmath>

#include "multimesh/data/pose.h"

namespace mm::synth {

/// T_world_camera of an optical frame (z forward, x right, y down) at `position` looking along
/// heading `yaw` (about world z, which is up) and `pitch` (up positive), rolled by `roll` about its
/// optical axis.
inline Pose look_pose(const Eigen::Vector3d& position, double yaw, double pitch, double roll) {
  const Eigen::Vector3d forward(std::cos(pitch) * std::cos(yaw), std::cos(pitch) * std::sin(yaw),
                                std::sin(pitch));
  const Eigen::Vector3d right = forward.cross(Eigen::Vector3d::UnitZ()).normalized();
  const Eigen::Vector3d down = forward.cross(right);
  Eigen::Matrix3d R;
  R.col(0) = right;
  R.col(1) = down;
  R.col(2) = forward;
  Pose T = Pose::Identity();
  T.linear() = R * Eigen::AngleAxisd(roll, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  T.translation() = position;
  return T;
}

/// A time stamp rounded to the microsecond, as the TUM files store it: the trajectory in memory
/// then equals the one read back.
inline double round_stamp(double t) { return std::round(t * 1e6) / 1e6; }

}  // namespace mm::synth
