#pragma once
// The anchor of bench_pgo: a plain Ceres solve in the formulation of Ceres' own
// examples/slam/pose_graph_3d (written here from its description, not copied): a position and a
// unit quaternion per pose, the relative-pose residual weighted by the square root of the edge's
// information, Eigen's quaternion manifold, Levenberg-Marquardt started from the file's vertices.

#include "multimesh/data/pose_graph.h"

namespace mm::bench {

struct PlainCeresResult {
  PoseGraph graph;  ///< the input graph with the solver's final vertices
  double seconds = 0;
  int iterations = 0;
  bool converged = false;  ///< Ceres ended on a tolerance, not on the iteration cap
};

/// Solves `graph` from its own vertices, the first vertex (lowest key) held fixed, on one thread
/// with sparse normal Cholesky, at most `max_iterations` Levenberg-Marquardt steps (the example's
/// 200).
PlainCeresResult solve_like_pose_graph_3d(const PoseGraph& graph, int max_iterations = 200);

}  // namespace mm::bench
