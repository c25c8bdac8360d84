// The back end over several ranks (distributed.h): the gathering mode, and the distributed one,
// block-coordinate descent on the seed's cost (section 3.1 (2)) with GNC-TLS weights updated
// between sweeps.

#include "multimesh/pgo/distributed.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>

#include "distributed_descent.h"
#include "distributed_graph.h"
#include "graph_checks.h"
#include "multimesh/data/error.h"
#include "multimesh/data/stopwatch.h"
#include "multimesh/pgo/chordal_residual.h"

namespace mm::pgo {
namespace {

// Every rank's edges that it counts (with their origin and one number each, such as a weight),
// and own vertices, gathered on rank 0 in read_g2o's order.
struct Gathered {
  PoseGraph graph;
  std::vector<double> values;  // per edge
};

Gathered gather_graph(const LocalGraph& local, const std::vector<double>& values,
                      Exchange& exchange) {
  MessageWriter w;
  std::uint64_t own = 0;
  for (const auto& [key, pose] : local.graph.vertices) own += local.owns(key);
  w.put(own);
  for (const auto& [key, pose] : local.graph.vertices) {
    if (!local.owns(key)) continue;
    w.put(key);
    put_pose(w, pose);
  }
  for (std::size_t e = 0; e < local.graph.edges.size(); ++e) {
    if (!local.counted[e]) continue;
    put_edge(w, local.graph.edges[e], local.origins[e]);
    w.put(values.empty() ? 1.0 : values[e]);
  }
  std::vector<std::string> to_rank(exchange.size());
  to_rank[0] = w.take();
  const std::vector<std::string> received = exchange.all_to_all(to_rank);
  Gathered out;
  if (exchange.rank() != 0) return out;
  struct Item {
    G2oOrigin origin;
    PoseGraphEdge edge;
    double value;
  };
  std::vector<Item> items;
  for (const std::string& bytes : received) {
    MessageReader r(bytes);
    const auto n = r.get<std::uint64_t>();
    for (std::uint64_t k = 0; k < n; ++k) {
      const Key key = r.get<Key>();
      out.graph.vertices[key] = get_pose(r);
    }
    while (!r.at_end()) {
      Item item;
      item.edge = get_edge(r, item.origin);
      item.value = r.get<double>();
      items.push_back(std::move(item));
    }
  }
  std::sort(items.begin(), items.end(),
            [](const Item& a, const Item& b) { return read_before(a.origin, b.origin); });
  for (Item& item : items) {
    out.graph.edges.push_back(std::move(item.edge));
    out.values.push_back(item.value);
  }
  return out;
}

// Rank 0's poses for each rank's own vertices.
void scatter_poses(const PoseGraph& solved, LocalGraph& local, Exchange& exchange) {
  std::vector<std::string> to_rank(exchange.size());
  if (exchange.rank() == 0) {
    std::vector<MessageWriter> w(exchange.size());
    for (const auto& [key, pose] : solved.vertices) {
      const int r = local.robot_rank.at(key_robot(key));
      w[r].put(key);
      put_pose(w[r], pose);
    }
    for (int r = 0; r < exchange.size(); ++r) to_rank[r] = w[r].take();
  }
  const std::string mine = exchange.all_to_all(to_rank)[0];
  MessageReader reader(mine);
  while (!reader.at_end()) {
    const Key key = reader.get<Key>();
    local.graph.vertices.at(key) = get_pose(reader);
  }
}

bool multi_robot(const LocalGraph& local) { return local.robot_rank.size() > 1; }

// Runs `work` on rank 0 alone; an InputError there is thrown on every rank (the others would
// otherwise wait for rank 0's next message forever).
template <typename Work>
void on_rank_zero(Exchange& exchange, Work&& work) {
  std::string error;
  if (exchange.rank() == 0) {
    try {
      work();
    } catch (const InputError& e) {
      error = e.what();
    }
  }
  if (const std::string first = exchange.first_error(error); !first.empty())
    throw InputError(first);
}

DistributedResult gather_and_solve(LocalGraph local, Exchange& exchange,
                                   const DistributedOptions& options) {
  DistributedResult out;
  exchange.set_stage("gather");
  Gathered all = gather_graph(local, {}, exchange);
  on_rank_zero(exchange, [&] {
    PgoOptions pgo = options.pgo;
    if (multi_robot(local) && options.robust_init) {
      out.init = robust_initialize(all.graph, options.init);
      out.initialized = true;
      all.graph = out.init.graph;
      out.init.graph = {};
      pgo.initialization_weights = out.init.edge_weights;
    }
    out.pgo = optimize_pose_graph(all.graph, pgo);
  });
  exchange.set_stage("scatter");
  scatter_poses(out.pgo.graph, local, exchange);
  if (exchange.rank() != 0) {
    for (const auto& [key, pose] : local.graph.vertices) {
      if (local.owns(key)) out.pgo.graph.vertices[key] = pose;
    }
  }
  return out;
}

// ---- the distributed mode

// Equations 4-6 need, per robot pair, only the inter-robot closures and the poses at their ends,
// and the scene's extent: rank 0 gets those, runs the robust initialisation, and sends every
// rank the robots' frames and the weight of every inter-robot closure.
void distributed_initialization(LocalGraph& local, Exchange& exchange,
                                const DistributedOptions& options, DistributedResult& out,
                                std::vector<double>& initialization_weights) {
  exchange.set_stage("initialization");
  PoseGraph own;
  for (const auto& [key, pose] : local.graph.vertices) {
    if (local.owns(key)) own.vertices.emplace(key, pose);
  }
  RobustInitOptions init = options.init;
  init.scene_extent = max_over_ranks(largest_robot_extent(own), exchange);

  MessageWriter w;
  for (std::size_t e = 0; e < local.graph.edges.size(); ++e) {
    const PoseGraphEdge& edge = local.graph.edges[e];
    if (!local.counted[e] || !edge.is_inter_robot()) continue;
    put_edge(w, edge, local.origins[e]);
    put_pose(w, local.graph.vertices.at(edge.from));
    put_pose(w, local.graph.vertices.at(edge.to));
  }
  std::vector<std::string> to_rank(exchange.size());
  to_rank[0] = w.take();
  const std::vector<std::string> received = exchange.all_to_all(to_rank);

  MessageWriter answer;
  on_rank_zero(exchange, [&] {
    struct Item {
      G2oOrigin origin;
      PoseGraphEdge edge;
    };
    std::vector<Item> items;
    PoseGraph separator;
    for (const std::string& bytes : received) {
      MessageReader r(bytes);
      while (!r.at_end()) {
        Item item;
        item.edge = get_edge(r, item.origin);
        separator.vertices[item.edge.from] = get_pose(r);
        separator.vertices[item.edge.to] = get_pose(r);
        items.push_back(std::move(item));
      }
    }
    std::sort(items.begin(), items.end(),
              [](const Item& a, const Item& b) { return read_before(a.origin, b.origin); });
    for (const Item& item : items) separator.edges.push_back(item.edge);
    out.init = robust_initialize(separator, init);
    out.init.graph = {};
    out.initialized = true;
    answer.put<std::uint64_t>(out.init.T_world_robot.size());
    for (const auto& [robot, T] : out.init.T_world_robot) {
      answer.put(robot);
      put_pose(answer, T);
    }
    for (std::size_t k = 0; k < items.size(); ++k) {
      answer.put(static_cast<std::uint64_t>(items[k].origin.file));
      answer.put(static_cast<std::uint64_t>(items[k].origin.line));
      answer.put(out.init.edge_weights[k]);
    }
  });
  const std::string bytes = exchange.broadcast(answer.take());
  MessageReader r(bytes);
  std::map<char, Pose> frames;
  const auto n = r.get<std::uint64_t>();
  for (std::uint64_t k = 0; k < n; ++k) {
    const char robot = r.get<char>();
    frames[robot] = get_pose(r);
  }
  std::map<std::pair<std::uint64_t, std::uint64_t>, double> weight_of;
  while (!r.at_end()) {
    const auto file = r.get<std::uint64_t>();
    const auto line = r.get<std::uint64_t>();
    weight_of[{file, line}] = r.get<double>();
  }
  for (auto& [key, pose] : local.graph.vertices) {
    const auto T = frames.find(key_robot(key));
    if (local.owns(key) && T != frames.end()) pose = T->second * pose;
  }
  exchange_boundary(local, exchange);
  initialization_weights.assign(local.graph.edges.size(), 1.0);
  for (std::size_t e = 0; e < local.graph.edges.size(); ++e) {
    if (!local.graph.edges[e].is_inter_robot()) continue;
    initialization_weights[e] = weight_of.at({local.origins[e].file, local.origins[e].line});
  }
}

double min_over_ranks(double value, Exchange& exchange) {
  return -max_over_ranks(-value, exchange);
}

// tls_initial_mu over the whole graph's closures: the least positive value of any rank.
double initial_mu(const std::vector<double>& costs, const LocalGraph& local, double c2,
                  Exchange& exchange) {
  std::vector<double> closures;
  for (std::size_t e = 0; e < costs.size(); ++e) {
    if (local.counted[e] && local.graph.edges[e].kind == EdgeKind::kLoopClosure)
      closures.push_back(costs[e]);
  }
  const double mu = tls_initial_mu(closures, c2);
  const double least =
      min_over_ranks(mu > 0 ? mu : std::numeric_limits<double>::infinity(), exchange);
  return std::isfinite(least) ? least : -1;
}

constexpr int kMaxSweepsPerGncStep = 50;
constexpr double kCompareTolerance = 1e-9;

struct GncState {
  std::vector<double> weights;  // per local edge; odometry stays 1
  std::vector<double> costs;    // per local edge |r_e|^2 at the current poses
  double mu = 0;
  int steps = 0;
};

// A weighted solve of one GNC step over the ranks, leaving the new poses in place.
using GncSolve = std::function<void(const std::vector<double>&)>;

// One phase of GNC-TLS steps as optimize.cpp's gnc_phase: the closures' TLS weights at mu (GNC
// paper eq. 14) from the current residuals, a weighted solve, mu *= 1.4; stop when every weight
// of the whole graph is within 1e-4 of 0 or 1, when the weighted cost changes by less than 1e-5
// relatively, or after the step cap. Both ranks of an edge between them hold the same poses and
// so compute the same weight.
void gnc_phase(Descent& d, const LocalGraph& local, Exchange& exchange, double c2,
               const GncSchedule& schedule, const GncSolve& solve, double previous_cost,
               double max_mu, GncState& state) {
  for (int step = 0; step < schedule.max_iterations && state.mu < max_mu; ++step) {
    for (std::size_t e = 0; e < state.weights.size(); ++e) {
      if (local.graph.edges[e].kind == EdgeKind::kLoopClosure)
        state.weights[e] = tls_weight(state.costs[e], c2, state.mu);
    }
    solve(state.weights);
    state.costs = d.edge_costs();
    ++state.steps;
    const double cost = d.cost(state.costs, state.weights);
    std::vector<double> closure_weights;
    for (std::size_t e = 0; e < state.weights.size(); ++e) {
      if (local.counted[e] && local.graph.edges[e].kind == EdgeKind::kLoopClosure)
        closure_weights.push_back(state.weights[e]);
    }
    const bool here_binary = tls_weights_converged(closure_weights, schedule.weight_tolerance);
    const bool binary = max_over_ranks(here_binary ? 0 : 1, exchange) == 0;
    const bool flat = previous_cost >= 0 &&
                      std::abs(cost - previous_cost) <=
                          schedule.relative_cost_tolerance * std::max(previous_cost, 1e-300);
    if (binary || flat) return;
    previous_cost = cost;
    state.mu *= schedule.mu_factor;
  }
}

// GNC-TLS over the ranks, in the phases of optimize.cpp's run_gnc: with the chordal start, the
// first steps run on the chordal relaxation (solved over the ranks) while mu is below
// gnc_relaxation_max_mu, the rest on the full cost, one sweep of warm-started
// Levenberg-Marquardt per step. Returns the weights; sets the initial cost.
std::vector<double> distributed_gnc(Descent& d, LocalGraph& local, Exchange& exchange,
                                    const std::vector<double>& initialization,
                                    const std::vector<Key>& anchors, const PgoOptions& options,
                                    DistributedResult& out) {
  const double c2 = chi_square_quantile(options.inlier_probability, 6);
  const std::vector<double> ones(local.graph.edges.size(), 1.0);
  const bool relaxation_first = options.init == Init::kChordal;
  const GncSolve relaxation_step = [&](const std::vector<double>& w) { d.relax(w, anchors); };
  // With several colours a step's weighted problem is solved to the tolerance a single-process
  // step stops at, not by one sweep: GNC follows the minimiser as mu grows, and a step left far
  // from it (blocks that have not yet felt each other's move) can end in another basin. With one
  // colour a sweep is the single-process step itself.
  const GncSolve full_cost_step = [&](const std::vector<double>& w) {
    const int sweeps = d.colours() == 1 ? 1 : kMaxSweepsPerGncStep;
    d.converge(w, options.max_iterations_per_gnc_step, options.gnc_step_function_tolerance, 0,
               options.gnc_step_function_tolerance, sweeps);
  };
  GncState state;
  state.weights = ones;
  if (relaxation_first) {
    relaxation_step(initialization);
    state.costs = d.edge_costs();
    out.pgo.initial_cost = d.cost(state.costs, ones);
  } else {
    out.pgo.initial_cost = d.cost(d.edge_costs(), ones);
    full_cost_step(ones);
    state.costs = d.edge_costs();
  }
  state.mu = initial_mu(state.costs, local, c2, exchange);
  if (state.mu <= 0) {
    spdlog::info("pgo: every loop closure is below the TLS threshold; GNC not needed");
    return state.weights;
  }
  if (relaxation_first) {
    gnc_phase(d, local, exchange, c2, options.gnc, relaxation_step, out.pgo.initial_cost,
              options.gnc_relaxation_max_mu, state);
    out.pgo.gnc_relaxation_iterations = state.steps;
  }
  gnc_phase(d, local, exchange, c2, options.gnc, full_cost_step,
            relaxation_first ? -1.0 : out.pgo.initial_cost, std::numeric_limits<double>::infinity(),
            state);
  out.pgo.gnc_iterations = state.steps;
  return state.weights;
}

// The truncated least-squares objective of an inlier set at the current poses, over the whole
// graph: the inliers' costs plus c^2 per rejected loop closure.
double tls_objective(Descent& d, const LocalGraph& local, Exchange& exchange,
                     const std::vector<double>& binary, double c2) {
  const std::vector<double> costs = d.edge_costs();
  double f = 0;
  for (std::size_t e = 0; e < costs.size(); ++e) {
    if (!local.counted[e]) continue;
    if (binary[e] > 0) {
      f += costs[e];
    } else if (local.graph.edges[e].kind == EdgeKind::kLoopClosure) {
      f += c2;
    }
  }
  return sum_over_ranks(f, exchange);
}

// optimize.cpp's local search on the TLS objective after GNC, over the ranks: re-admit the
// rejected closures whose |r|^2 is below 4 c^2, solve, keep as inliers the closures then below
// c^2, solve again, and accept the new set only if the TLS objective decreased (optimize.cpp
// says why the band).
template <typename Solve>
void tls_local_search(Descent& d, const LocalGraph& local, Exchange& exchange, double c2,
                      const Solve& solve, std::vector<double>& binary, std::map<Key, Pose>& best,
                      double& best_cost) {
  constexpr double kReadmitBand = 4;
  d.set_own_poses(best);
  double best_tls = tls_objective(d, local, exchange, binary, c2);
  for (int round = 0; round < 3; ++round) {
    const std::vector<double> costs = d.edge_costs();
    std::vector<double> trial = binary;
    int readmitted = 0;
    for (std::size_t e = 0; e < trial.size(); ++e) {
      if (trial[e] == 0 && costs[e] <= kReadmitBand * c2) {
        trial[e] = 1;
        readmitted += local.counted[e];
      }
    }
    if (sum_over_ranks(readmitted, exchange) == 0) break;
    solve(trial);
    const std::vector<double> widened = d.edge_costs();
    for (std::size_t e = 0; e < trial.size(); ++e) {
      if (local.graph.edges[e].kind == EdgeKind::kLoopClosure && trial[e] > 0 && widened[e] > c2)
        trial[e] = 0;
    }
    const double trial_cost = solve(trial);
    const double trial_tls = tls_objective(d, local, exchange, trial, c2);
    const bool unchanged = max_over_ranks(trial == binary ? 0 : 1, exchange) == 0;
    if (!(trial_tls < best_tls) || unchanged) break;
    binary = trial;
    best = d.own_poses();
    best_cost = trial_cost;
    best_tls = trial_tls;
  }
  d.set_own_poses(best);
}

// Every rank checks its edges before any solve (index_and_check names a bad one).
void check_local_graph(const LocalGraph& local, Exchange& exchange, const PgoOptions& options) {
  std::string error;
  try {
    index_and_check(local.graph);
    if (options.init == Init::kOdometry)
      throw InputError("the odometry start is not available distributed (use chordal or vertices)");
  } catch (const InputError& e) {
    error = e.what();
  }
  if (const std::string first = exchange.first_error(error); !first.empty())
    throw InputError(first);
}

// optimize_pose_graph over the ranks: GNC, then the solve on the inliers from the GNC estimate
// and, with the chordal start, from a chordal initialisation of the inliers alone, keeping the
// lower cost.
DistributedResult descend(LocalGraph local, Exchange& exchange, const DistributedOptions& options) {
  DistributedResult out;
  const Stopwatch stopwatch;
  const PgoOptions& pgo = options.pgo;
  check_local_graph(local, exchange, pgo);
  std::vector<double> initialization(local.graph.edges.size(), 1.0);
  if (multi_robot(local) && options.robust_init) {
    distributed_initialization(local, exchange, options, out, initialization);
  }
  exchange.set_stage("optimization");
  const std::vector<Key> anchors = component_anchors(local, exchange, {}, &out.pgo.components);
  if (out.pgo.components > 1) {
    spdlog::warn(
        "pgo: the graph has {} connected components; each is held at its first vertex's input "
        "pose, so their relative placement is not determined by the data",
        out.pgo.components);
  }
  Descent d(local, exchange, anchors);
  const std::map<Key, Pose> start = d.own_poses();
  const bool gnc = pgo.robust == Robust::kGnc;
  std::vector<double> gnc_weights(local.graph.edges.size(), 1.0);
  if (gnc) {
    gnc_weights = distributed_gnc(d, local, exchange, initialization, anchors, pgo, out);
  } else {
    if (pgo.init == Init::kChordal)
      d.relax(initialization, component_anchors(local, exchange, initialization, nullptr));
    out.pgo.initial_cost = d.cost(d.edge_costs(), gnc_weights);
  }
  std::vector<double> binary(gnc_weights.size());
  for (std::size_t e = 0; e < binary.size(); ++e) binary[e] = gnc_weights[e] >= 0.5 ? 1.0 : 0.0;
  // The candidates (from the GNC estimate, from the inliers' chordal start, the local search's
  // sets) are compared after descents stopped at kCompareTolerance, within about 1e-8 of their
  // minima (measured); only the one kept is taken on to the stopping rule. Most sweeps were the
  // candidates' (the 49-robot grid on 2 ranks: 1,218 of 1,276).
  const auto solve_inliers = [&](const std::vector<double>& weights, double tolerance) {
    return d.converge(weights, pgo.max_iterations, pgo.function_tolerance,
                      pgo.max_newton_iterations, tolerance, options.max_sweeps);
  };
  const auto compare_inliers = [&](const std::vector<double>& weights) {
    return solve_inliers(weights, kCompareTolerance);
  };
  double cost = compare_inliers(binary);
  std::map<Key, Pose> best = d.own_poses();
  const bool rejected_here =
      std::any_of(binary.begin(), binary.end(), [](double w) { return w == 0; });
  const bool rejected_any = max_over_ranks(rejected_here ? 1 : 0, exchange) > 0;
  if (gnc && rejected_any && pgo.init == Init::kChordal) {
    d.set_own_poses(start);
    d.reset_relaxation();
    d.relax(binary, component_anchors(local, exchange, binary, nullptr));
    const double refined = compare_inliers(binary);
    if (refined < cost) {
      cost = refined;
      best = d.own_poses();
    }
  }
  if (gnc) {
    tls_local_search(d, local, exchange, chi_square_quantile(pgo.inlier_probability, 6),
                     compare_inliers, binary, best, cost);
    // The weights reported stay consistent with the inlier set (inlier: weight >= 0.5).
    for (std::size_t e = 0; e < binary.size(); ++e) {
      if ((binary[e] > 0) != (gnc_weights[e] >= 0.5)) gnc_weights[e] = binary[e];
    }
  }
  d.set_own_poses(best);
  cost = solve_inliers(binary, options.relative_cost_tolerance);
  out.sweeps = d.sweeps();
  out.colours = d.colours();
  out.gnc_sweeps = out.pgo.gnc_iterations;

  exchange.set_stage("gather");
  Gathered all = gather_graph(local, gnc_weights, exchange);
  PgoResult& r = out.pgo;
  r.graph = std::move(all.graph);
  r.iterations = static_cast<int>(sum_over_ranks(d.iterations(), exchange));
  r.cost = cost;
  r.converged = d.sweeps() < options.max_sweeps;
  if (exchange.rank() == 0) {
    r.edge_weights = all.values;
    for (std::size_t e = 0; e < r.graph.edges.size(); ++e) {
      const bool inlier = r.edge_weights[e] >= 0.5;
      r.inlier.push_back(inlier);
      if (r.graph.edges[e].kind == EdgeKind::kLoopClosure) (inlier ? r.inliers : r.outliers)++;
    }
  } else {
    for (const auto& [key, pose] : local.graph.vertices) {
      if (local.owns(key)) r.graph.vertices[key] = pose;
    }
  }
  r.seconds = stopwatch.seconds();
  return out;
}

}  // namespace

std::vector<std::size_t> files_of_rank(std::size_t files, int rank, int ranks) {
  std::vector<std::size_t> mine;
  const RankShare share = share_of_rank(files, rank, ranks);
  for (std::size_t f = share.begin; f < share.end; ++f) mine.push_back(f);
  return mine;
}

DistributedResult optimize_distributed(PoseGraphShare share, Exchange& exchange,
                                       const DistributedOptions& options) {
  exchange.set_stage("distribution");
  LocalGraph local = distribute_graph(std::move(share), exchange, options.file_names);
  int robots = 0;
  for (const auto& [robot, rank] : local.robot_rank) robots += rank == exchange.rank();
  DistributedResult out = options.mode == DistributedMode::kGather
                              ? gather_and_solve(std::move(local), exchange, options)
                              : descend(std::move(local), exchange, options);
  out.rank_robots = robots;
  return out;
}

}  // namespace mm::pgo
