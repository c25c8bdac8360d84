#pragma once
// Trajectory error metrics (Sturm et al. 2012, the TUM RGB-D benchmark's ATE and RPE): the one
// implementation behind `multimesh eval-traj` and the evaluation in `multimesh run`'s report.

#include <cstddef>
#include <vector>

#include "multimesh/data/trajectory.h"

namespace mm::pgo {

struct TrajectoryMetricsOptions {
  /// RPE compares the motion over this many consecutive paired poses.
  int rpe_delta = 1;
  /// When positive, RPE pairs every pose instead with the one nearest in time `rpe_delta_seconds`
  /// later (TUM evaluate_rpe --fixed_delta --delta_unit s; as there, not with the last pose).
  double rpe_delta_seconds = 0;
};

/// Poses of an estimate and of its ground truth at the same stamps.
struct PosePairs {
  std::vector<double> stamps;  ///< of the estimate's poses, increasing
  std::vector<Pose> estimate;
  std::vector<Pose> ground_truth;
};

/// Every estimate pose beside the ground truth at its stamp, interpolated as dataset-format.md
/// specifies for poses at depth stamps (Trajectory::at: linear in translation, slerp in
/// rotation). Interpolation rather than TUM associate.py's nearest stamp within 20 ms: a nearest
/// stamp up to 20 ms away counts the motion over that time (2 cm at 1 m/s) as trajectory error.
/// Estimate poses where the ground truth has none (outside its span or inside a gap longer than
/// Trajectory::kMaxInterpolationGap) are left out.
PosePairs pair_with_ground_truth(const Trajectory& estimate, const Trajectory& ground_truth);

/// Position errors |T p_estimate - p_truth| over paired positions.
struct PositionErrors {
  double rmse = 0;  ///< metres: sqrt(mean |T p_est - p_true|^2)
  double mean = 0;
  double max = 0;
  std::size_t pairs = 0;
};
PositionErrors position_errors(const std::vector<Eigen::Vector3d>& estimate,
                               const std::vector<Eigen::Vector3d>& truth,
                               const Pose& T_truth_estimate);

/// The rigid transform T minimising sum |T * source_k - target_k|^2 (Umeyama 1991 without scale,
/// Eigen::umeyama; Horn's closed form, as the TUM benchmark's evaluate_ate.py).
Pose align_rigid(const std::vector<Eigen::Vector3d>& source,
                 const std::vector<Eigen::Vector3d>& target);

struct TrajectoryErrors {
  int pairs = 0;                      ///< paired poses
  double ate_rmse = 0;                ///< after the best SE(3) alignment (Horn / Umeyama)
  double ate_mean = 0;                ///< mean aligned position error
  double ate_rmse_unaligned = 0;      ///< in the given frame, no alignment
  double ate_max = 0;                 ///< largest aligned position error
  double rpe_translation_rmse = 0;    ///< metres per rpe_delta poses
  double rpe_rotation_rmse_deg = 0;   ///< degrees per rpe_delta poses
  Pose alignment = Pose::Identity();  ///< T_groundtruth_estimate of the best fit
};

/// Metrics of one estimate against its ground truth. Throws InputError when fewer than 3 poses
/// can be paired (an alignment needs at least 3).
TrajectoryErrors evaluate_trajectory(const Trajectory& estimate, const Trajectory& ground_truth,
                                     const TrajectoryMetricsOptions& options = {});

/// Several robots in one shared frame: per robot as evaluate_trajectory, and overall with one
/// common alignment over all robots' pairs (RPE pooled over robots).
struct MultiTrajectoryErrors {
  std::vector<TrajectoryErrors> per_robot;
  TrajectoryErrors overall;
};
MultiTrajectoryErrors evaluate_trajectories(const std::vector<Trajectory>& estimates,
                                            const std::vector<Trajectory>& ground_truths,
                                            const TrajectoryMetricsOptions& options = {});

}  // namespace mm::pgo
