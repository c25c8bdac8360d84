#pragma once
// The weighted chordal least-squares problem on Ceres, built once and re-solved with new edge
// weights (GNC) from the current estimate.

#include <memory>
#include <vector>

#include "graph_checks.h"
#include "multimesh/data/pose_graph.h"
#include "pose_block.h"

namespace mm::pgo {

struct SolveReport {
  int iterations = 0;
  bool converged = false;
};

class ChordalProblem {
 public:
  /// `anchors`: vertex indices held constant (the first vertex of each component).
  ChordalProblem(const PoseGraph& graph, const GraphIndex& index,
                 const std::vector<EdgeWeights>& weights, const std::vector<int>& anchors);
  ~ChordalProblem();
  ChordalProblem(const ChordalProblem&) = delete;
  ChordalProblem& operator=(const ChordalProblem&) = delete;

  void set_poses(const std::vector<Pose>& poses);
  std::vector<Pose> poses() const;
  /// GNC weight of each edge (0 switches an edge off), read by the residuals at the next solve.
  void set_edge_weights(const std::vector<double>& weights) { edge_weights_ = weights; }

  /// Levenberg-Marquardt with sparse Cholesky, single-threaded so that results do not depend on
  /// the machine's thread count. Stops when the relative cost change is below
  /// `function_tolerance` or after `max_iterations`.
  SolveReport solve(int max_iterations, double function_tolerance, bool verbose);

  /// Second-order polish of the current estimate with the current edge weights (newton_refine.h):
  /// the step that takes the linearly converging Levenberg-Marquardt result to the optimum.
  SolveReport refine(int max_iterations);

  /// |r_e|^2 of every edge at the current estimate (unweighted by GNC).
  std::vector<double> edge_costs() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::vector<double> edge_weights_;
};

}  // namespace mm::pgo
