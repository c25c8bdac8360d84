#include "failure_detection.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "multimesh/odometry/odometry.h"

namespace mm::odometry {
namespace {

// A median of fewer residuals than this says little about the segment's usual residual.
constexpr std::size_t kMinHistory = 5;

}  // namespace

void ResidualHistory::add(double rms) {
  recent_.push_back(rms);
  while (recent_.size() > std::size_t(length_)) recent_.pop_front();
}

double ResidualHistory::median() const {
  if (recent_.size() < kMinHistory) return 0;
  std::vector<double> values(recent_.begin(), recent_.end());
  auto mid = values.begin() + values.size() / 2;
  std::nth_element(values.begin(), mid, values.end());
  return *mid;
}

TrackingFailure detect_failure(const AlignmentResult& alignment, const Pose& motion, double dt,
                               std::size_t reference_points, const ResidualHistory& history,
                               const OdometryOptions& options) {
  const double fraction =
      alignment.samples ? double(alignment.inliers) / double(alignment.samples) : 0.0;
  if (fraction < options.min_inlier_fraction) return TrackingFailure::kTooFewInliers;
  // The same share of the reference's points: a frame that sees a sliver of what the keyframe saw
  // (an occluder nearer than the sensor's range over the rest) pairs that sliver well and holds
  // the pose with it no better than a sliver can.
  if (double(alignment.inliers) < options.min_inlier_fraction * double(reference_points)) {
    return TrackingFailure::kTooFewInliers;
  }
  const double usual = history.median();
  if (usual > 0 && alignment.geometric_rms_m > options.residual_floor_m &&
      alignment.geometric_rms_m > options.residual_factor * usual) {
    return TrackingFailure::kLargeResidual;
  }
  const double angle_deg = Eigen::AngleAxisd(motion.linear()).angle() * 180.0 / M_PI;
  if (motion.translation().norm() > options.max_speed * dt ||
      angle_deg > options.max_angular_speed_deg * dt) {
    return TrackingFailure::kJump;
  }
  return TrackingFailure::kNone;
}

}  // namespace mm::odometry
