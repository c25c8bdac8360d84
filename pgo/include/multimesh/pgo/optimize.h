#pragma once
// Robust pose-graph optimisation (seed section 3.1 (2)) on Ceres: the chordal cost, weights from
// each edge's information (SE-Sync), chordal initialisation, GNC with truncated least squares over
// loop closures. No Ceres in this header.

#include <string>
#include <vector>

#include "multimesh/data/pose_graph.h"
#include "multimesh/pgo/gnc.h"

namespace mm::pgo {

enum class Robust { kNone, kGnc };
enum class Init {
  kChordal,   ///< chordal relaxation (default; what lets a local solver reach the global optimum)
  kVertices,  ///< the graph's own vertex values
  kOdometry,  ///< odometry chaining from each robot's first vertex
};

struct PgoOptions {
  Robust robust = Robust::kGnc;
  Init init = Init::kChordal;
  /// TLS threshold: c^2 = chi2inv(inlier_probability, 6) on an edge's chordal cost |r|^2 (GTSAM's
  /// 0.5 chi2inv on its 0.5 |r|^2 is the same threshold). See docs/backend.md for why dof 6.
  /// 0.9999 rather than GTSAM's 0.9-0.99: 1 - p is a per-closure false-rejection rate, and with
  /// thousands of closures 0.99 leaves tens of true ones out, which bends the solution (torus3D:
  /// 1.6% of its extent); 1 - p below 1/m keeps that expected number under one for m closures.
  double inlier_probability = 0.9999;
  GncSchedule gnc;
  /// Levenberg-Marquardt iteration cap for the final solve and for each GNC step.
  int max_iterations = 200;
  /// With the chordal start, GNC steps run on the chordal relaxation while mu is below this (and
  /// its weights have not converged), then on the full cost (optimize.cpp says why).
  double gnc_relaxation_max_mu = 1.0;
  /// Per GNC step on the full cost, warm-started from the previous step's estimate.
  int max_iterations_per_gnc_step = 3;
  /// Relative cost change that ends the Levenberg-Marquardt solve before the second-order polish
  /// (which then converges in 3-5 steps; measured on sphere2500, torus3D, cubicle).
  double function_tolerance = 1e-3;
  /// Cap on the damped Riemannian Newton steps that finish every solve (quadratic convergence).
  int max_newton_iterations = 20;
  /// Each GNC step only needs an approximate minimiser of its weighted problem.
  double gnc_step_function_tolerance = 1e-5;
  /// Optional per-edge weights (0 = leave out) used only to compute the chordal initialisation,
  /// e.g. the inter-robot closures robust_initialize() rejected. Empty: every edge.
  std::vector<double> initialization_weights;
  /// Print Ceres' per-iteration log (debugging).
  bool verbose = false;
};

struct PgoResult {
  PoseGraph graph;                   ///< the input graph with optimised vertices
  std::vector<double> edge_weights;  ///< GNC weight per edge (1 for odometry; all 1 without GNC)
  std::vector<bool> inlier;          ///< edge_weights >= 0.5
  double cost = 0;            ///< SE-Sync objective sum w_e |r_e|^2 over inlier edges (no 1/2)
  double initial_cost = 0;    ///< the same objective at the starting point (all edges)
  int iterations = 0;         ///< Levenberg-Marquardt iterations, summed over GNC steps
  int newton_iterations = 0;  ///< second-order polish iterations
  int gnc_iterations = 0;     ///< GNC outer steps (0 without GNC or when all edges are inliers)
  /// Of those, the steps solved on the chordal relaxation (the first phase with the chordal start).
  int gnc_relaxation_iterations = 0;
  double seconds = 0;  ///< wall time of optimize_pose_graph
  double initialization_seconds = 0;
  int inliers = 0;         ///< loop closures kept
  int outliers = 0;        ///< loop closures rejected
  int components = 1;      ///< connected components of the graph (each anchored at its first pose)
  bool converged = false;  ///< the final polish reached the optimum to rounding
};

/// Optimises a pose graph. The first vertex (and the first vertex of every other connected
/// component, with a warning) is held fixed. Throws InputError on edges to unknown vertices,
/// non-finite values or an information matrix whose translation or rotation block is not positive
/// definite (naming the edge).
PgoResult optimize_pose_graph(const PoseGraph& graph, const PgoOptions& options = {});

}  // namespace mm::pgo
