#include "multimesh/pgo/trajectory_metrics.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "multimesh/data/error.h"

namespace mm::pgo {
namespace {

struct Pairs {
  std::vector<double> stamps;  ///< of the estimate's poses
  std::vector<Pose> estimate;
  std::vector<Pose> ground_truth;
};

// Nearest ground-truth timestamp for each estimate pose, within the gap; each ground-truth pose
// used at most once, in order.
Pairs associate(const Trajectory& estimate, const Trajectory& ground_truth, double max_dt) {
  Pairs pairs;
  const auto& gt = ground_truth.poses();
  std::size_t g = 0;
  for (const StampedPose& e : estimate.poses()) {
    while (g + 1 < gt.size() &&
           std::abs(gt[g + 1].timestamp - e.timestamp) <= std::abs(gt[g].timestamp - e.timestamp)) {
      ++g;
    }
    if (g < gt.size() && std::abs(gt[g].timestamp - e.timestamp) <= max_dt) {
      pairs.stamps.push_back(e.timestamp);
      pairs.estimate.push_back(e.pose);
      pairs.ground_truth.push_back(gt[g].pose);
      ++g;
    }
  }
  return pairs;
}

struct RpeSums {
  double translation_sq = 0;
  double rotation_sq = 0;
  int count = 0;
};

void add_rpe_pair(const Pairs& p, std::size_t i, std::size_t j, RpeSums& sums) {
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

void accumulate_rpe(const Pairs& p, const TrajectoryMetricsOptions& options, RpeSums& sums) {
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

TrajectoryErrors errors_of(const std::vector<Pairs>& groups,
                           const TrajectoryMetricsOptions& options) {
  std::vector<Eigen::Vector3d> est, gt;
  RpeSums rpe;
  for (const Pairs& p : groups) {
    for (std::size_t k = 0; k < p.estimate.size(); ++k) {
      est.push_back(p.estimate[k].translation());
      gt.push_back(p.ground_truth[k].translation());
    }
    accumulate_rpe(p, options, rpe);
  }
  if (est.size() < 3) {
    throw InputError("trajectory metrics: only " + std::to_string(est.size()) +
                     " poses of the estimate match ground-truth timestamps (at least 3 needed)");
  }
  TrajectoryErrors out;
  out.pairs = static_cast<int>(est.size());
  out.alignment = align_rigid(est, gt);
  double sum = 0, sum_unaligned = 0;
  for (std::size_t k = 0; k < est.size(); ++k) {
    const double d = (out.alignment * est[k] - gt[k]).norm();
    sum += d * d;
    sum_unaligned += (est[k] - gt[k]).squaredNorm();
    out.ate_max = std::max(out.ate_max, d);
  }
  out.ate_rmse = std::sqrt(sum / est.size());
  out.ate_rmse_unaligned = std::sqrt(sum_unaligned / est.size());
  if (rpe.count > 0) {
    out.rpe_translation_rmse = std::sqrt(rpe.translation_sq / rpe.count);
    out.rpe_rotation_rmse_deg = std::sqrt(rpe.rotation_sq / rpe.count);
  }
  return out;
}

}  // namespace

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
  return errors_of({associate(estimate, ground_truth, options.max_time_difference)}, options);
}

MultiTrajectoryErrors evaluate_trajectories(const std::vector<Trajectory>& estimates,
                                            const std::vector<Trajectory>& ground_truths,
                                            const TrajectoryMetricsOptions& options) {
  if (estimates.size() != ground_truths.size()) {
    throw InputError("trajectory metrics: " + std::to_string(estimates.size()) + " estimates but " +
                     std::to_string(ground_truths.size()) + " ground truths");
  }
  MultiTrajectoryErrors out;
  std::vector<Pairs> groups;
  for (std::size_t r = 0; r < estimates.size(); ++r) {
    groups.push_back(associate(estimates[r], ground_truths[r], options.max_time_difference));
    out.per_robot.push_back(errors_of({groups.back()}, options));
  }
  out.overall = errors_of(groups, options);
  return out;
}

}  // namespace mm::pgo
