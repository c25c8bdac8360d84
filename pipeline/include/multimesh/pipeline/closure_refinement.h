#pragma once
// Loop closures re-measured from the depth frames they name: point-to-plane ICP between the two
// frames, started from the measured pose. A front end's registration (the synthetic and split
// sets model 3 mm and 0.2 degrees per axis) is the largest error left in the optimised poses, and
// the map inherits it; the depth of both frames is at hand here. Only closures the robust
// optimisation kept are refined, so ICP never starts from an outlier's wrong pose.

#include <cstddef>
#include <map>
#include <string>
#include <vector>

#include "multimesh/data/dataset.h"
#include "multimesh/data/pose_graph.h"
#include "multimesh/pgo/optimize.h"
#include "multimesh/pipeline/pose_graph_builder.h"

namespace mm::pipeline {

/// What refine_loop_closures did (its config, ClosureRefinementConfig, is in config.h).
struct ClosureRefinementStats {
  std::size_t attempted = 0;  ///< inlier closures whose two depth frames were found
  std::size_t refined = 0;    ///< of those, re-measured
  std::size_t missing_frame = 0;
  std::size_t low_overlap = 0;
  std::size_t ill_conditioned = 0;
  std::size_t not_converged = 0;
  std::size_t moved_too_far = 0;
  double mean_translation_change = 0;  ///< metres, over the refined closures
  double mean_rotation_change_deg = 0;
  /// Mean squared Mahalanobis distance of the changes under the measured closures' noise.
  double mean_change_chi2 = 0;
  /// The bound it was held to: the config's quantile of the mean of `refined` chi-square
  /// variables with 6 degrees of freedom (0 with nothing refined).
  double max_mean_change_chi2 = 0;
  /// The refined closures replaced the measured ones (mean_change_chi2 within the config's bound).
  bool applied = false;
};

/// Replaces the measurement and information of every loop-closure edge of `graph` (built by
/// build_pose_graph from `closures`) that `inlier` flags and whose registration passes the
/// config's tests, unless the registrations disagree with the measured closures as a whole
/// (mean_change_chi2 above its bound, max_mean_change_chi2): then `graph` is left as it was. A
/// sample of config.sample_size closures is registered first, and the others only if the sample
/// does not already disagree beyond the bound for its number (the counts then cover the sample).
/// Frames are read from each robot's depth.txt by the closure's stamps; a stamp with no depth frame
/// keeps the closure as measured (counted). Registrations run in parallel; the result does not
/// depend on the thread count. Throws InputError for an unreadable image.
ClosureRefinementStats refine_loop_closures(PoseGraph& graph, const BuiltPoseGraph& built,
                                            const std::vector<NumberedClosure>& closures,
                                            const std::vector<bool>& inlier,
                                            const std::vector<RobotRecording>& robots,
                                            const ClosureRefinementConfig& config);

/// Solves `graph` again from `previous` (its vertices and GNC inlier flags) with the outliers
/// left out and no robust kernel: the refined closures' final least squares. The result keeps
/// `previous`'s weights and inlier flags and holds every edge of `graph`.
pgo::PgoResult resolve_with_inliers(const PoseGraph& graph, const pgo::PgoResult& previous,
                                    const pgo::PgoOptions& options);

}  // namespace mm::pipeline
