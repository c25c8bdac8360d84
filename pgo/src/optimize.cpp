// Robust pose-graph optimisation: seed section 3.1 (2), the cost
//   sum_odometry r^2 + sum_loop-closures rho(r^2)
// with r the chordal residual and rho the truncated least squares, minimised by GNC.

#include "multimesh/pgo/optimize.h"

#include <spdlog/spdlog.h>

#include <cmath>
#include <functional>
#include <limits>
#include <optional>
#include <stdexcept>

#include "ceres_solver.h"
#include "chordal_relaxation.h"
#include "graph_checks.h"
#include "multimesh/data/stopwatch.h"
#include "multimesh/pgo/chordal_init.h"
#include "multimesh/pgo/chordal_residual.h"

namespace mm::pgo {
namespace {

std::vector<Pose> as_vector(const std::map<Key, Pose>& poses) {
  std::vector<Pose> out;
  out.reserve(poses.size());
  for (const auto& [key, pose] : poses) out.push_back(pose);
  return out;
}

std::vector<Pose> initial_poses(const PoseGraph& graph, const PgoOptions& options) {
  switch (options.init) {
    case Init::kChordal:
      return as_vector(chordal_initialization(graph, options.initialization_weights));
    case Init::kOdometry:
      return as_vector(odometry_initialization(graph));
    case Init::kVertices:
      break;
  }
  return as_vector(graph.vertices);
}

// The first vertex of each connected component is held fixed (the gauge of that component).
std::vector<int> anchors_of(const std::vector<int>& component) {
  std::vector<int> anchors;
  for (std::size_t v = 0; v < component.size(); ++v) {
    if (component[v] == static_cast<int>(anchors.size())) anchors.push_back(static_cast<int>(v));
  }
  return anchors;
}

double weighted_sum(const std::vector<double>& costs, const std::vector<double>& weights) {
  double f = 0;
  for (std::size_t e = 0; e < costs.size(); ++e) f += weights[e] * costs[e];
  return f;
}

// Threshold on an edge's chordal cost |r|^2 (no 1/2). For small errors |r|^2 is the squared
// Mahalanobis norm of a 6-dof error (3 rotation, 3 translation: vec(R_j - R_i R_ij) has 9 numbers
// but only 3 degrees of freedom), so an inlier's |r|^2 is chi-square with 6 dof.
double tls_threshold(const PgoOptions& options) {
  return chi_square_quantile(options.inlier_probability, 6);
}

std::vector<double> closure_entries(const std::vector<double>& values,
                                    const std::vector<std::size_t>& closures) {
  std::vector<double> out;
  out.reserve(closures.size());
  for (std::size_t e : closures) out.push_back(values[e]);
  return out;
}

// A weighted solve of one GNC step: takes per-edge weights, leaves its estimate in the problem
// and returns every edge's |r_e|^2 there.
using GncSolve = std::function<std::vector<double>(const std::vector<double>&)>;

struct GncState {
  std::vector<double> weights;  // per edge; odometry stays 1
  std::vector<double> costs;    // per edge |r_e|^2 at the current estimate
  double mu = 0;
  int steps = 0;
};

// GNC-TLS steps as GTSAM's GncOptimizer (reference-notes.md): closed-form TLS weights of the loop
// closures at mu (GNC paper eq. 14) from the current residuals, a weighted solve, mu *= 1.4;
// stop when every weight is within 1e-4 of 0 or 1, when the weighted cost changes by less than
// 1e-5 relatively, or after the step cap. `previous_cost` < 0: no cost to compare the first step
// with.
void gnc_phase(const std::vector<std::size_t>& closures, double c2, const GncSchedule& schedule,
               const GncSolve& solve, const char* phase, double previous_cost, double max_mu,
               GncState& state) {
  for (int step = 0; step < schedule.max_iterations && state.mu < max_mu; ++step) {
    for (std::size_t e : closures) state.weights[e] = tls_weight(state.costs[e], c2, state.mu);
    state.costs = solve(state.weights);
    ++state.steps;
    const double cost = weighted_sum(state.costs, state.weights);
    const std::vector<double> closure_weights = closure_entries(state.weights, closures);
    const bool weights_binary = tls_weights_converged(closure_weights, schedule.weight_tolerance);
    const bool cost_flat = previous_cost >= 0 &&
                           std::abs(cost - previous_cost) <=
                               schedule.relative_cost_tolerance * std::max(previous_cost, 1e-300);
    spdlog::debug("pgo: GNC step {} ({}) mu {:.3g} cost {:.6g} rejected {}, weight 0: {}",
                  state.steps, phase, state.mu, cost,
                  std::count_if(closure_weights.begin(), closure_weights.end(),
                                [](double w) { return w < 0.5; }),
                  std::count(closure_weights.begin(), closure_weights.end(), 0.0));
    if (weights_binary || cost_flat) return;
    previous_cost = cost;
    state.mu *= schedule.mu_factor;
  }
}

// GNC-TLS over the loop closures (odometry edges are known inliers, weight 1). The first step is
// the convex surrogate: the least-squares problem over all edges, from which mu starts at
// min c^2 / (2 r^2 - c^2) (skip GNC when no residual exceeds c^2 / 2).
//
// With the chordal initialisation the steps first run on the chordal relaxation itself (a linear
// least-squares problem: one warm-started conjugate-gradient solve per step, see
// chordal_relaxation.h), until its weights converge or mu reaches gnc_relaxation_max_mu; the same
// schedule then continues from there on the full chordal cost (at most
// max_iterations_per_gnc_step Levenberg-Marquardt iterations per step, warm-started, with only the
// edges of weight > 0 in the factorisation), until its own weights converge. Why: while many
// random outliers have weight > 0 every sparse factorisation of the full problem is nearly dense
// (sphere2500 with 50% outliers: 12 s per Levenberg-Marquardt iteration), so the gross outliers
// are sorted out where the solve is cheap, and the closures near the threshold are decided by the
// full cost's own residuals, on a sparse problem. Other starts run the full-cost steps only, from
// a least-squares solve of all edges.
std::vector<double> run_gnc(const PoseGraph& graph, const GraphIndex& index,
                            const std::vector<EdgeWeights>& edge_weights,
                            const std::vector<int>& anchors, const PgoOptions& options,
                            ChordalProblem& problem, PgoResult& result) {
  const double c2 = tls_threshold(options);
  std::vector<std::size_t> closures;
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    if (graph.edges[e].kind == EdgeKind::kLoopClosure) closures.push_back(e);
  }
  GncState state;
  state.weights.assign(graph.edges.size(), 1.0);
  const GncSolve full_cost_step = [&](const std::vector<double>& w) {
    problem.set_edge_weights(w);
    result.iterations += problem
                             .solve(options.max_iterations_per_gnc_step,
                                    options.gnc_step_function_tolerance, options.verbose)
                             .iterations;
    return problem.edge_costs();
  };
  const bool relaxation_first = options.init == Init::kChordal;
  std::optional<ChordalRelaxation> relaxation;
  GncSolve relaxation_step;
  if (relaxation_first) {
    relaxation.emplace(graph, index, edge_weights);
    relaxation_step = [&](const std::vector<double>& w) {
      problem.set_poses(relaxation->solve_iterative(w, anchors));
      return problem.edge_costs();
    };
    const Stopwatch stopwatch;
    state.costs = relaxation_step(
        options.initialization_weights.empty() ? state.weights : options.initialization_weights);
    result.initialization_seconds = stopwatch.seconds();
    result.initial_cost = weighted_sum(state.costs, state.weights);
  } else {
    state.costs = full_cost_step(state.weights);
  }
  if (closures.empty()) return state.weights;
  state.mu = tls_initial_mu(closure_entries(state.costs, closures), c2);
  if (state.mu <= 0) {
    spdlog::info("pgo: every loop closure is below the TLS threshold; GNC not needed");
    return state.weights;
  }
  if (relaxation_first) {
    gnc_phase(closures, c2, options.gnc, relaxation_step, "chordal relaxation", result.initial_cost,
              options.gnc_relaxation_max_mu, state);
    result.gnc_relaxation_iterations = state.steps;
  }
  gnc_phase(closures, c2, options.gnc, full_cost_step, "full cost",
            relaxation_first ? -1.0 : result.initial_cost, std::numeric_limits<double>::infinity(),
            state);
  result.gnc_iterations = state.steps;
  return state.weights;
}

// Levenberg-Marquardt (Ceres) to a loose tolerance, then the second-order polish that converges
// quadratically where Levenberg-Marquardt only crawls (newton_refine.h).
SolveReport solve_and_refine(ChordalProblem& problem, const PgoOptions& options,
                             PgoResult& result) {
  const SolveReport coarse =
      problem.solve(options.max_iterations, options.function_tolerance, options.verbose);
  const SolveReport fine = problem.refine(options.max_newton_iterations);
  result.iterations += coarse.iterations;
  result.newton_iterations += fine.iterations;
  return fine;
}

// The truncated least-squares objective of an inlier set at the problem's current estimate: the
// inliers' costs plus c^2 per rejected loop closure.
double tls_objective(const PoseGraph& graph, const std::vector<double>& costs,
                     const std::vector<double>& binary, double c2) {
  double f = 0;
  for (std::size_t e = 0; e < costs.size(); ++e) {
    if (binary[e] > 0) {
      f += costs[e];
    } else if (graph.edges[e].kind == EdgeKind::kLoopClosure) {
      f += c2;
    }
  }
  return f;
}

// Local search on the TLS objective after GNC, which is a heuristic and can stop in a slightly
// worse minimum: re-admit the rejected closures whose |r|^2 is below kReadmitBand c^2, solve, keep
// as inliers the closures then below c^2, solve again, and accept the new set only if the TLS
// objective decreased. Why the band: a true closure left out lets the graph relax away from it, so
// its residual grows past c^2 (torus3D: clean residuals 6-13, 35-65 when left out), while random
// outliers stay orders of magnitude above. On torus3D with 10% outliers GNC left out one closure
// whose re-admission lowers the TLS objective by 0.43 (24227.48 -> 24227.05) and moves the
// solution by 0.16 m.
SolveReport tls_local_search(const PoseGraph& graph, const PgoOptions& options,
                             ChordalProblem& problem, std::vector<double>& binary,
                             std::vector<Pose>& best, double& best_cost, SolveReport report,
                             PgoResult& result) {
  constexpr double kReadmitBand = 4;
  const double c2 = tls_threshold(options);
  problem.set_poses(best);
  double best_tls = tls_objective(graph, problem.edge_costs(), binary, c2);
  for (int round = 0; round < 3; ++round) {
    const std::vector<double> costs = problem.edge_costs();
    std::vector<double> trial = binary;
    int readmitted = 0;
    for (std::size_t e = 0; e < trial.size(); ++e) {
      if (trial[e] == 0 && costs[e] <= kReadmitBand * c2) {
        trial[e] = 1;
        ++readmitted;
      }
    }
    if (readmitted == 0) break;
    problem.set_edge_weights(trial);
    solve_and_refine(problem, options, result);
    const std::vector<double> widened = problem.edge_costs();
    for (std::size_t e = 0; e < trial.size(); ++e) {
      if (graph.edges[e].kind == EdgeKind::kLoopClosure && trial[e] > 0 && widened[e] > c2)
        trial[e] = 0;
    }
    problem.set_edge_weights(trial);
    const SolveReport trial_report = solve_and_refine(problem, options, result);
    const std::vector<double> trial_costs = problem.edge_costs();
    const double trial_tls = tls_objective(graph, trial_costs, trial, c2);
    spdlog::debug("pgo: TLS local search: {} re-admitted, TLS {:.8g} -> {:.8g}", readmitted,
                  best_tls, trial_tls);
    if (!(trial_tls < best_tls) || trial == binary) {
      problem.set_poses(best);
      break;
    }
    binary = trial;
    best = problem.poses();
    best_cost = weighted_sum(trial_costs, binary);
    best_tls = trial_tls;
    report = trial_report;
  }
  problem.set_edge_weights(binary);
  return report;
}

}  // namespace

PgoResult optimize_pose_graph(const PoseGraph& graph, const PgoOptions& options) {
  const Stopwatch stopwatch;
  const GraphIndex index = index_and_check(graph);
  const std::vector<EdgeWeights> weights = all_edge_weights(graph);
  PgoResult result;
  result.graph = graph;
  if (graph.vertices.empty()) {
    result.seconds = stopwatch.seconds();
    return result;
  }
  const std::vector<int> component = connected_components(index, {}, &result.components);
  if (result.components > 1) {
    spdlog::warn(
        "pgo: the graph has {} connected components; each is held at its first vertex's input "
        "pose, so their relative placement is not determined by the data",
        result.components);
  }

  if (!options.initialization_weights.empty() &&
      options.initialization_weights.size() != graph.edges.size()) {
    throw std::invalid_argument("optimize_pose_graph: initialization_weights needs one per edge");
  }
  const std::vector<int> anchors = anchors_of(component);
  ChordalProblem problem(graph, index, weights, anchors);
  const bool gnc = options.robust == Robust::kGnc;
  // GNC with the chordal start solves its own first step on the relaxation (run_gnc).
  if (!(gnc && options.init == Init::kChordal)) {
    problem.set_poses(initial_poses(graph, options));
    result.initialization_seconds = stopwatch.seconds();
    const std::vector<double> costs = problem.edge_costs();
    result.initial_cost = weighted_sum(costs, std::vector<double>(costs.size(), 1.0));
  }

  std::vector<double> gnc_weights(graph.edges.size(), 1.0);
  if (gnc) gnc_weights = run_gnc(graph, index, weights, anchors, options, problem, result);

  // Final solve on the inliers alone (binary weights), from the GNC estimate; and, when the chordal
  // initialisation is in use, also from a chordal initialisation of the inliers alone, keeping the
  // lower objective: with the outliers gone, that start is what reaches the global optimum.
  std::vector<double> binary(graph.edges.size());
  for (std::size_t e = 0; e < binary.size(); ++e) binary[e] = gnc_weights[e] >= 0.5 ? 1.0 : 0.0;
  problem.set_edge_weights(binary);
  SolveReport report = solve_and_refine(problem, options, result);
  std::vector<Pose> best = problem.poses();
  double best_cost = weighted_sum(problem.edge_costs(), binary);
  const bool rejected_any =
      std::any_of(binary.begin(), binary.end(), [](double w) { return w == 0; });
  if (options.robust == Robust::kGnc && rejected_any && options.init == Init::kChordal) {
    problem.set_poses(as_vector(chordal_initialization(graph, binary)));
    const SolveReport refined = solve_and_refine(problem, options, result);
    const double refined_cost = weighted_sum(problem.edge_costs(), binary);
    if (refined_cost < best_cost) {
      best_cost = refined_cost;
      best = problem.poses();
      report = refined;
    }
  }
  if (gnc) {
    report = tls_local_search(graph, options, problem, binary, best, best_cost, report, result);
    // The weights reported stay consistent with the inlier set (inlier: weight >= 0.5).
    for (std::size_t e = 0; e < binary.size(); ++e) {
      if ((binary[e] > 0) != (gnc_weights[e] >= 0.5)) gnc_weights[e] = binary[e];
    }
  }
  result.converged = report.converged;
  result.cost = best_cost;
  result.edge_weights = gnc_weights;
  result.inlier.resize(graph.edges.size());
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    result.inlier[e] = binary[e] > 0;
    if (graph.edges[e].kind != EdgeKind::kLoopClosure) continue;
    (result.inlier[e] ? result.inliers : result.outliers)++;
  }
  for (std::size_t v = 0; v < index.keys.size(); ++v)
    result.graph.vertices[index.keys[v]] = best[v];
  result.seconds = stopwatch.seconds();
  return result;
}

}  // namespace mm::pgo
