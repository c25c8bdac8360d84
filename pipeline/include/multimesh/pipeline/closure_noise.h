#pragma once
// The noise of loop closures that came without one, measured from their residuals at the solved
// poses instead of assumed. A dataset's loop_closures.txt states no noise, so its closures enter
// the graph with PoseGraphNoise's assumed loop sigmas (a few millimetres: what RGB-D registration
// gives); a front end that matched features without a depth refinement is centimetres off, and
// closures told they are three times better than they are bend the graph against the odometry and
// against the sub-maps' dense registrations.

#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "multimesh/data/pose_graph.h"

namespace mm::pipeline {

struct ClosureNoiseEstimate {
  std::size_t closures = 0;      ///< closures the estimate is over
  double translation_sigma = 0;  ///< per axis, metres
  double rotation_sigma = 0;     ///< per axis, radians (rotation vector components)
};

/// The per-axis noise of the edges `edges` of `solved`, from their residuals
/// E = Z^-1 X_from^-1 X_to at the solved vertices (translation, and rotation vector): every edge,
/// not only the robust solve's inliers, whose choice depends on the noise assumed; outliers are
/// clipped instead (1.4826 x the median absolute component first, then the rms of the residuals
/// within the 99 % bound of chi-square with 3 degrees of freedom, three times). Residuals at the
/// optimum are smaller than the noise by what each edge pulled the solution towards itself, so
/// the estimate is a lower bound: it can show that an assumed noise was too small, not that it
/// was too large. Fewer than 6 edges give no estimate (closures 0).
/// The per-axis sigma of 3-vectors with outliers among them: 1.4826 x the median absolute
/// component first, then, three times, the rms component of the vectors within the 99 % bound of
/// chi-square with 3 degrees of freedom at the current sigma. 0 for no vectors.
double clipped_sigma(const std::vector<Eigen::Vector3d>& residuals);

ClosureNoiseEstimate estimate_closure_noise(const PoseGraph& solved,
                                            const std::vector<std::size_t>& edges);

}  // namespace mm::pipeline
