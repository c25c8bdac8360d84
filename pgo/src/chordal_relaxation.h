#pragma once
// The chordal relaxation of the weighted chordal cost (Carlone et al. 2015): rotations by linear
// least squares with R unconstrained, projected onto SO(3), then translations given them. Built
// once per graph and re-solved for new edge weights, which is what GNC's convex first phase does
// at every mu step (optimize.cpp).

#include <vector>

#include "graph_checks.h"
#include "multimesh/data/pose_graph.h"

namespace mm::pgo {

class ChordalRelaxation {
 public:
  ChordalRelaxation(const PoseGraph& graph, const GraphIndex& index,
                    const std::vector<EdgeWeights>& weights);

  /// Exact solve by sparse LDLT. The first vertex of each connected component over the edges with
  /// weight > 0 keeps its input pose (the gauge). `edge_weights` may be empty (all ones).
  std::vector<Pose> solve_direct(const std::vector<double>& edge_weights) const;

  /// Jacobi-preconditioned conjugate gradients, warm-started from the previous call's solution
  /// (the input poses at the first call), the vertices in `anchors` held at their input poses.
  /// Why iterative: random outlier closures join far-apart poses, and the sparse Cholesky factor
  /// of such a graph is nearly dense (torus3D with 50% outliers: 46 s per factorisation), while
  /// the same edges make the system well conditioned (CG: about 40 iterations, 0.1 s). A
  /// proximal term 1e-10 (mean diagonal) |x - x_previous|^2 keeps the system definite when zero
  /// weights cut a part of the graph off its anchor; that part then stays where it was.
  std::vector<Pose> solve_iterative(const std::vector<double>& edge_weights,
                                    const std::vector<int>& anchors);

 private:
  std::vector<std::pair<int, int>> edge_vertices_;
  std::vector<EdgeWeights> weights_;
  std::vector<Pose> measurements_;
  std::vector<Pose> input_;
  // Warm start of the iterative solves: per vertex the 3x3 unknowns of the rotation rows
  // (unprojected) and the translation.
  std::vector<Eigen::Matrix3d> previous_rotations_;
  std::vector<Eigen::Vector3d> previous_translations_;
};

}  // namespace mm::pgo
