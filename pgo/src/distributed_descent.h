#pragma once
// Block-coordinate descent over ranks on the seed's cost (section 3.1 (2)), and its chordal
// relaxation solved over the ranks. A rank's block is its own robots' poses; its copies of other
// ranks' poses and the graph's anchors are held fixed while it solves. Ranks of one colour share no
// edge, so they solve at the same time; the colours take turns, each followed by an exchange of the
// poses at the edges between ranks (Gauss-Seidel over the colours). Internal to mm_pgo.

#include <map>
#include <memory>
#include <vector>

#include "ceres_solver.h"
#include "distributed_graph.h"
#include "graph_checks.h"

namespace mm::pgo {

class Descent {
 public:
  /// `anchors`: the graph's fixed vertices (component_anchors), sorted.
  Descent(LocalGraph& local, Exchange& exchange, const std::vector<Key>& anchors);
  ~Descent();

  /// |r_e|^2 of every local edge at the current poses (the same bits on both ranks of an edge).
  std::vector<double> edge_costs() const;
  /// sum_e w_e |r_e|^2 over the whole graph.
  double cost(const std::vector<double>& costs, const std::vector<double>& weights);

  /// One sweep of warm-started Levenberg-Marquardt (then `newton_iterations` of the second-order
  /// polish) on every block, colour by colour.
  void sweep(const std::vector<double>& weights, int lm_iterations, double lm_tolerance,
             int newton_iterations);

  /// Sweeps with Nesterov's momentum, as accelerated RBCD (RBCD++) does, until one lowers the
  /// cost by less than `tolerance` relatively; returns the cost (see distributed_descent.cpp).
  double converge(const std::vector<double>& weights, int lm_iterations, double lm_tolerance,
                  int newton_iterations, double tolerance, int max_sweeps);

  /// The chordal relaxation for `weights`, solved over the ranks as ChordalRelaxation's
  /// solve_iterative solves it (distributed_cg.h): rotations unconstrained, projected onto SO(3),
  /// then translations. The vertices in `fixed` (keys, sorted) keep their current poses; a part
  /// that zero weights cut off every fixed vertex stays where it was (the proximal term). Every
  /// solve after the first starts from the previous one's unprojected rotations.
  void relax(const std::vector<double>& weights, const std::vector<Key>& fixed);
  /// Forgets the warm start of relax() (the next one starts from the current poses).
  void reset_relaxation();

  std::map<Key, Pose> own_poses() const;
  void set_own_poses(const std::map<Key, Pose>& own);

  int colours() const { return colours_; }
  int sweeps() const { return sweeps_; }
  int iterations() const { return iterations_; }
  /// Conjugate-gradient iterations of relax(), each one exchange of boundary values.
  int cg_iterations() const { return cg_iterations_; }

 private:
  template <typename Solve>
  void by_colour(Solve&& solve);
  void extrapolate(const std::map<Key, Pose>& x, const std::map<Key, Pose>& x_before, double gamma);
  std::vector<Pose> local_poses() const;

  LocalGraph& local_;
  Exchange& exchange_;
  GraphIndex index_;
  std::vector<EdgeWeights> edge_info_;
  std::vector<Pose> measurements_;
  std::unique_ptr<ChordalProblem> problem_;
  std::vector<int> colour_;
  int colours_ = 1;
  int sweeps_ = 0;
  int iterations_ = 0;
  int cg_iterations_ = 0;
  // relax(): per local vertex R^T, unprojected (the warm start); empty until the first call.
  std::vector<Eigen::Matrix3d> rows_;
};

}  // namespace mm::pgo
