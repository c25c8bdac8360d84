#include "multimesh/synth/drift.h"

#include <cmath>

#include "multimesh/synth/random.h"

namespace mm::synth {

Eigen::Matrix3d exp_so3(const Eigen::Vector3d& omega) {
  const double angle = omega.norm();
  if (angle < 1e-12) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix();
}

Trajectory simulate_odometry(const Trajectory& groundtruth, const DriftModel& model,
                             std::uint64_t seed) {
  Rng rng(seed);
  std::vector<StampedPose> out;
  out.reserve(groundtruth.size());
  Pose odom = Pose::Identity();
  const double deg = M_PI / 180.0;
  const auto& gt = groundtruth.poses();
  for (std::size_t k = 0; k < gt.size(); ++k) {
    if (k > 0) {
      const Pose step = gt[k - 1].pose.inverse() * gt[k].pose;
      const double travelled = step.translation().norm();
      Pose noisy = step;
      noisy.translation() *= 1.0 + model.scale_bias;
      // The camera's up axis is -y (optical frame: y down); a yaw bias turns about it.
      const double yaw = model.yaw_bias_deg_per_m * deg * travelled;
      Eigen::Vector3d omega(0.0, -yaw, 0.0);
      const double walk = std::sqrt(travelled);
      Eigen::Vector3d dt;
      for (int i = 0; i < 3; ++i)
        omega[i] += rng.normal(model.rotation_walk_deg_per_sqrt_m * deg * walk);
      for (int i = 0; i < 3; ++i) dt[i] = rng.normal(model.translation_walk_m_per_sqrt_m * walk);
      noisy.linear() = noisy.linear() * exp_so3(omega);
      noisy.translation() += dt;
      odom = odom * noisy;
      // Re-orthonormalise: hundreds of products drift off SO(3) in the last digits.
      odom.linear() = Eigen::Quaterniond(odom.linear()).normalized().toRotationMatrix();
    }
    out.push_back({gt[k].timestamp, odom});
  }
  return Trajectory(std::move(out));
}

}  // namespace mm::synth
