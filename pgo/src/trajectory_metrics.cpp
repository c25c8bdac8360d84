#include "multimesh/pgo/trajectory_metrics.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <optional>

#include "multimesh/data/error.h"

namespace mm::pgo {
namespace {

struct RpeSums {
  double translation_sq = 0;
  double rotation_sq = 0;
  int count = 0;
};

void add_rpe_pair(const PosePairs& p, std::size_t i, std::size_t j, RpeSums& sums) {
  const Pose motion_est = p.estimate[i].inverse() * p.estimate[j];
  const Pose motion_gt = p.ground_truth[i].inverse() * p.ground_truth[j];
  const Pose error = motion_gt.inverse() * motion_est;
  sums.translation_sq += error.translation().squaredNorm();
  const double angle = Eigen::AngleAxisd(error.linear()).angle() * 180 / M_PI;
  sums.rotation_sq += angle * angle;
  ++sums.count;
}

// Index of the stamp nearest to t (the earlier one on a tie).
std::size_t nearest_stamp(const std::vector<double>& stamps, double t) {
  const auto after = std::lower_bound(stamps.begin(), stamps.end(), t);
  if (after == stamps.begin()) return 0;
  if (after == stamps.end()) return stamps.size() - 1;
  const std::size_t j = std::size_t(after - stamps.begin());
  return t - stamps[j - 1] <= stamps[j] - t ? j - 1 : j;
}

void accumulate_rpe(const PosePairs& p, const TrajectoryMetricsOptions& options, RpeSums& sums) {
  const std::size_t n = p.estimate.size();
  if (options.rpe_delta_seconds > 0) {
    for (std::size_t i = 0; i < n; ++i) {
      const std::size_t j = nearest_stamp(p.stamps, p.stamps[i] + options.rpe_delta_seconds);
      if (j + 1 != n) add_rpe_pair(p, i, j, sums);
    }
    return;
  }
  const std::size_t delta = std::size_t(options.rpe_delta);
  for (std::size_t k = 0; k + delta < n; ++k) add_rpe_pair(p, k, k + delta, sums);
}

TrajectoryErrors errors_of(const std::vector<PosePairs>& groups,
                           const TrajectoryMetricsOptions& options) {
  std::vector<Eigen::Vector3d> est, gt;
  RpeSums rpe;
  for (const PosePairs& p : groups) {
    for (std::size_t k = 0; k < p.estimate.size(); ++k) {
      est.push_back(p.estimate[k].translation());
      gt.push_back(p.ground_truth[k].translation());
    }
    accumulate_rpe(p, options, rpe);
  }
  if (est.size() < 3) {
    throw InputError("trajectory metrics: only " + std::to_string(est.size()) +
                     " poses of the estimate fall inside the ground truth's time span (at least 3 "
                     "needed)");
  }
  TrajectoryErrors out;
  out.pairs = static_cast<int>(est.size());
  out.alignment = align_rigid(est, gt);
  const PositionErrors aligned = position_errors(est, gt, out.alignment);
  out.ate_rmse = aligned.rmse;
  out.ate_mean = aligned.mean;
  out.ate_max = aligned.max;
  out.ate_rmse_unaligned = position_errors(est, gt, Pose::Identity()).rmse;
  if (rpe.count > 0) {
    out.rpe_translation_rmse = std::sqrt(rpe.translation_sq / rpe.count);
    out.rpe_rotation_rmse_deg = std::sqrt(rpe.rotation_sq / rpe.count);
  }
  return out;
}

}  // namespace

PosePairs pair_with_ground_truth(const Trajectory& estimate, const Trajectory& ground_truth) {
  PosePairs pairs;
  for (const StampedPose& e : estimate.poses()) {
    const std::optional<Pose> truth = ground_truth.at(e.timestamp);
    if (!truth) continue;
    pairs.stamps.push_back(e.timestamp);
    pairs.estimate.push_back(e.pose);
    pairs.ground_truth.push_back(*truth);
  }
  return pairs;
}

PositionErrors position_errors(const std::vector<Eigen::Vector3d>& estimate,
                               const std::vector<Eigen::Vector3d>& truth,
                               const Pose& T_truth_estimate) {
  assert(estimate.size() == truth.size());
  PositionErrors out;
  out.pairs = estimate.size();
  if (out.pairs == 0) return out;
  double sum_sq = 0, sum = 0;
  for (std::size_t k = 0; k < out.pairs; ++k) {
    const double d = (T_truth_estimate * estimate[k] - truth[k]).norm();
    sum_sq += d * d;
    sum += d;
    out.max = std::max(out.max, d);
  }
  out.rmse = std::sqrt(sum_sq / double(out.pairs));
  out.mean = sum / double(out.pairs);
  return out;
}

Pose align_rigid(const std::vector<Eigen::Vector3d>& source,
                 const std::vector<Eigen::Vector3d>& target) {
  Eigen::Matrix3Xd src(3, source.size()), dst(3, target.size());
  for (std::size_t k = 0; k < source.size(); ++k) {
    src.col(k) = source[k];
    dst.col(k) = target[k];
  }
  Pose T = Pose::Identity();
  T.matrix() = Eigen::umeyama(src, dst, false);
  return T;
}

TrajectoryErrors evaluate_trajectory(const Trajectory& estimate, const Trajectory& ground_truth,
                                     const TrajectoryMetricsOptions& options) {
  return errors_of({pair_with_ground_truth(estimate, ground_truth)}, options);
}

MultiTrajectoryErrors evaluate_trajectories(const std::vector<Trajectory>& estimates,
                                            const std::vector<Trajectory>& ground_truths,
                                            const TrajectoryMetricsOptions& options) {
  if (estimates.size() != ground_truths.size()) {
    throw InputError("trajectory metrics: " + std::to_string(estimates.size()) + " estimates but " +
                     std::to_string(ground_truths.size()) + " ground truths");
  }
  MultiTrajectoryErrors out;
  std::vector<PosePairs> groups;
  for (std::size_t r = 0; r < estimates.size(); ++r) {
    groups.push_back(pair_with_ground_truth(estimates[r], ground_truths[r]));
    out.per_robot.push_back(errors_of({groups.back()}, options));
  }
  out.overall = errors_of(groups, options);
  return out;
}

}  // namespace mm::pgo
