#pragma once
// Second-order refinement of the chordal objective on SE(3)^n: damped Riemannian Newton steps.
//
// Why: Gauss-Newton (what Ceres does) converges only linearly on these graphs near the optimum,
// because it drops the curvature of SO(3) inside R^9 weighed by the ambient gradient (the Lagrange
// multiplier of the orthogonality constraint). That term is small per pose, but it dominates the
// graph's slowest modes, where J^T J is tiny: Levenberg-Marquardt then moves poses metres per
// iteration while the cost barely changes (sphere2500: 45 iterations; torus3D: more than 200).
// With it the steps converge quadratically, in a few iterations.

#include <vector>

#include "multimesh/pgo/chordal_residual.h"
#include "pose_block.h"

namespace mm::pgo {

struct RefineEdge {
  int i = 0;
  int j = 0;
  Eigen::Matrix3d R_ij;
  Eigen::Vector3d t_ij;
  EdgeWeights weights;
  double gnc_weight = 1;  ///< 0 leaves the edge out
};

struct RefineReport {
  int iterations = 0;
  bool converged = false;  ///< gradient norm below tolerance (relative to the first)
  double cost = 0;         ///< sum w_e |r_e|^2 at the end
};

/// Refines `blocks` in place; blocks listed in `fixed` do not move. Each iteration solves
/// (H + lambda D) delta = -g with H the exact Riemannian Hessian (sparse Cholesky) and accepts the
/// step only if the objective decreases, so it never makes the objective worse.
RefineReport newton_refine(std::vector<PoseBlock, Eigen::aligned_allocator<PoseBlock>>& blocks,
                           const std::vector<RefineEdge>& edges, const std::vector<int>& fixed,
                           int max_iterations, double relative_gradient_tolerance = 1e-10);

}  // namespace mm::pgo
