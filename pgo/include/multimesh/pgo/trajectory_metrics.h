#pragma once
// Trajectory error metrics (Sturm et al. 2012, the TUM RGB-D benchmark's ATE and RPE).

#include <vector>

#include "multimesh/data/trajectory.h"

namespace mm::pgo {

struct TrajectoryMetricsOptions {
  /// Estimate and ground-truth poses are paired by nearest timestamp within this gap (TUM's
  /// associate.py default).
  double max_time_difference = 0.02;
  /// RPE compares the motion over this many consecutive paired poses.
  int rpe_delta = 1;
  /// When positive, RPE pairs every pose instead with the one nearest in time `rpe_delta_seconds`
  /// later (TUM evaluate_rpe --fixed_delta --delta_unit s; as there, not with the last pose).
  double rpe_delta_seconds = 0;
};

struct TrajectoryErrors {
  int pairs = 0;                      ///< associated poses
  double ate_rmse = 0;                ///< after the best SE(3) alignment (Horn / Umeyama)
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

/// The rigid transform T minimising sum |T * source_k - target_k|^2 (Umeyama 1991 without scale).
Pose align_rigid(const std::vector<Eigen::Vector3d>& source,
                 const std::vector<Eigen::Vector3d>& target);

}  // namespace mm::pgo
