#pragma once
// Simulated odometry: the ground-truth motion between consecutive frames with a bias and a random
// walk added, chained from the identity so that each robot's odometry lives in its own frame.

#include <cstdint>

#include "multimesh/data/trajectory.h"

namespace mm::synth {

struct DriftModel {
  double scale_bias = 0.01;         ///< relative error of every translation (wheel scale)
  double yaw_bias_deg_per_m = 1.0;  ///< heading bias about the camera's up axis per metre
  double translation_walk_m_per_sqrt_m = 0.003;  ///< random walk of position, sigma per sqrt(metre)
  double rotation_walk_deg_per_sqrt_m = 0.15;    ///< random walk of attitude, sigma per sqrt(metre)
};

/// Odometry T_odom_camera for every pose of `groundtruth` (same stamps): the first pose is the
/// identity, each next pose composes the true increment T_{k-1}^-1 T_k with the drift of `model`.
/// Deterministic for a seed.
Trajectory simulate_odometry(const Trajectory& groundtruth, const DriftModel& model,
                             std::uint64_t seed);

/// Rotation by an axis-angle vector (radians).
Eigen::Matrix3d exp_so3(const Eigen::Vector3d& omega);

}  // namespace mm::synth
