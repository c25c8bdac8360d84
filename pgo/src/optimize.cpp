// Robust pose-graph optimisation: seed section 3.1 (2), the cost
//   sum_odometry r^2 + sum_loop-closures rho(r^2)
// with r the chordal residual and rho the truncated least squares, minimised by GNC.

#include "multimesh/pgo/optimize.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>

#include "ceres_solver.h"
#include "graph_checks.h"
#include "multimesh/pgo/chordal_init.h"
#include "multimesh/pgo/chordal_residual.h"

namespace mm::pgo {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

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

// GNC-TLS over the loop closures (odometry edges are known inliers, weight 1), as GTSAM's
// GncOptimizer: solve the least-squares problem, start mu from the largest residual, then alternate
// the closed-form weight update with a weighted solve, mu *= 1.4, until the weights are binary, the
// weighted cost stops changing, or the step cap. Returns the final weights.
std::vector<double> run_gnc(const PoseGraph& graph, const PgoOptions& options,
                            ChordalProblem& problem, PgoResult& result) {
  // Threshold on an edge's chordal cost |r|^2 (no 1/2). For small errors |r|^2 is the squared
  // Mahalanobis norm of a 6-dof error (3 rotation, 3 translation: vec(R_j - R_i R_ij) has 9 numbers
  // but only 3 degrees of freedom), so an inlier's |r|^2 is chi-square with 6 dof.
  const double c2 = chi_square_quantile(options.inlier_probability, 6);
  std::vector<double> weights(graph.edges.size(), 1.0);
  std::vector<std::size_t> closures;
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    if (graph.edges[e].kind == EdgeKind::kLoopClosure) closures.push_back(e);
  }
  problem.set_edge_weights(weights);
  result.iterations += problem
                           .solve(options.max_iterations_per_gnc_step,
                                  options.gnc_step_function_tolerance, options.verbose)
                           .iterations;
  if (closures.empty()) return weights;

  std::vector<double> costs = problem.edge_costs();
  std::vector<double> closure_costs;
  for (std::size_t e : closures) closure_costs.push_back(costs[e]);
  double mu = tls_initial_mu(closure_costs, c2);
  if (mu <= 0) {
    spdlog::info("pgo: every loop closure is below the TLS threshold; GNC not needed");
    return weights;
  }
  double previous_cost = weighted_sum(costs, weights);
  for (int step = 0; step < options.gnc.max_iterations; ++step) {
    for (std::size_t e : closures) weights[e] = tls_weight(costs[e], c2, mu);
    problem.set_edge_weights(weights);
    result.iterations += problem
                             .solve(options.max_iterations_per_gnc_step,
                                    options.gnc_step_function_tolerance, options.verbose)
                             .iterations;
    result.gnc_iterations = step + 1;
    costs = problem.edge_costs();
    const double cost = weighted_sum(costs, weights);
    std::vector<double> closure_weights;
    for (std::size_t e : closures) closure_weights.push_back(weights[e]);
    const bool weights_binary =
        tls_weights_converged(closure_weights, options.gnc.weight_tolerance);
    const bool cost_flat = std::abs(cost - previous_cost) <=
                           options.gnc.relative_cost_tolerance * std::max(previous_cost, 1e-300);
    spdlog::debug("pgo: GNC step {} mu {:.3g} cost {:.6g} rejected {}", step + 1, mu, cost,
                  std::count_if(closure_weights.begin(), closure_weights.end(),
                                [](double w) { return w < 0.5; }));
    if (weights_binary || cost_flat) break;
    previous_cost = cost;
    mu *= options.gnc.mu_factor;
  }
  return weights;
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

}  // namespace

PgoResult optimize_pose_graph(const PoseGraph& graph, const PgoOptions& options) {
  const auto start = Clock::now();
  const GraphIndex index = index_and_check(graph);
  const std::vector<EdgeWeights> weights = all_edge_weights(graph);
  PgoResult result;
  result.graph = graph;
  if (graph.vertices.empty()) {
    result.seconds = seconds_since(start);
    return result;
  }
  const std::vector<int> component = connected_components(index, {}, &result.components);
  if (result.components > 1) {
    spdlog::warn(
        "pgo: the graph has {} connected components; each is held at its first vertex's input "
        "pose, so their relative placement is not determined by the data",
        result.components);
  }

  const std::vector<Pose> start_poses = initial_poses(graph, options);
  result.initialization_seconds = seconds_since(start);
  ChordalProblem problem(graph, index, weights, anchors_of(component));
  problem.set_poses(start_poses);
  {
    const std::vector<double> costs = problem.edge_costs();
    result.initial_cost = weighted_sum(costs, std::vector<double>(costs.size(), 1.0));
  }

  std::vector<double> gnc_weights(graph.edges.size(), 1.0);
  if (options.robust == Robust::kGnc) gnc_weights = run_gnc(graph, options, problem, result);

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
  result.seconds = seconds_since(start);
  return result;
}

}  // namespace mm::pgo
