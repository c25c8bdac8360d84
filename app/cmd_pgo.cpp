// `multimesh pgo GRAPH.g2o [MORE.g2o ...] -o OUT.g2o`: robust pose-graph optimisation (seed section
// 3.1). A multi-robot graph (GTSAM symbol keys of more than one robot) is first robustly
// initialised (equations 4-6) into the lowest robot's frame. With --mpi (under mpirun) the files
// are shared out over the ranks and the back end runs distributed (pgo/distributed.h).

#include <spdlog/spdlog.h>

#include <Eigen/Geometry>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>

#include "commands.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/mpi/mpi_exchange.h"
#include "multimesh/pgo/distributed.h"
#include "multimesh/pgo/optimize.h"
#include "multimesh/pgo/robust_init.h"

namespace mm::app {
namespace {

struct PgoCommand {
  std::vector<std::string> graphs;
  std::string output;
  std::string stats;
  std::string robust = "gnc";
  std::string init = "chordal";
  bool robust_init = true;
  bool mpi = false;
  std::string mpi_mode = "distributed";
  pgo::PgoOptions options;
  pgo::RobustInitOptions init_options;
};

std::string robot_label(char robot) {
  return robot >= 33 && robot < 127 ? std::string(1, robot)
                                    : std::to_string(static_cast<unsigned char>(robot));
}

nlohmann::json pose_json(const Pose& pose) {
  const Eigen::Quaterniond q(pose.linear());
  return {{"translation", {pose.translation().x(), pose.translation().y(), pose.translation().z()}},
          {"quaternion_xyzw", {q.x(), q.y(), q.z(), q.w()}}};
}

nlohmann::json init_json(const pgo::RobustInitResult& init) {
  nlohmann::json frames = nlohmann::json::object();
  for (const auto& [robot, T] : init.T_world_robot) frames[robot_label(robot)] = pose_json(T);
  nlohmann::json roots = nlohmann::json::object();
  for (const auto& [robot, root] : init.group_root) roots[robot_label(robot)] = robot_label(root);
  nlohmann::json unaligned = nlohmann::json::array();
  for (char robot : init.unaligned_robots) unaligned.push_back(robot_label(robot));
  nlohmann::json pairs = nlohmann::json::array();
  for (const pgo::PairAlignment& p : init.pairs) {
    pairs.push_back({{"robots", {robot_label(p.robot_a), robot_label(p.robot_b)}},
                     {"candidates", p.candidates},
                     {"inliers", p.inliers},
                     {"usable", p.usable}});
  }
  return {{"root", robot_label(init.root)},
          {"T_world_robot", frames},
          {"group_root", roots},
          {"unaligned_robots", unaligned},
          {"pairs", pairs}};
}

void set_options(PgoCommand& c) {
  c.options.robust = c.robust == "none" ? pgo::Robust::kNone : pgo::Robust::kGnc;
  c.options.init = c.init == "vertices"   ? pgo::Init::kVertices
                   : c.init == "odometry" ? pgo::Init::kOdometry
                                          : pgo::Init::kChordal;
}

// The optimised graph and the summary (on rank 0 of a distributed run).
void report(const PgoCommand& c, const pgo::PgoResult& r, nlohmann::json stats) {
  write_g2o(c.output, r.graph);
  nlohmann::json rejected = nlohmann::json::array();
  for (std::size_t e = 0; e < r.graph.edges.size(); ++e) {
    if (r.graph.edges[e].kind == EdgeKind::kLoopClosure && !r.inlier[e]) {
      rejected.push_back({r.graph.edges[e].from, r.graph.edges[e].to});
    }
  }
  spdlog::info(
      "pgo: {} poses, {} edges; cost {:.6g} (from {:.6g}); {} loop closures kept, {} rejected; "
      "{} LM + {} Newton iterations, {} GNC steps; {:.2f} s",
      r.graph.vertices.size(), r.graph.edges.size(), r.cost, r.initial_cost, r.inliers, r.outliers,
      r.iterations, r.newton_iterations, r.gnc_iterations, r.seconds);
  if (c.stats.empty()) return;
  stats["cost"] = r.cost;
  stats["initial_cost"] = r.initial_cost;
  stats["seconds"] = r.seconds;
  stats["initialization_seconds"] = r.initialization_seconds;
  stats["iterations"] = r.iterations;
  stats["newton_iterations"] = r.newton_iterations;
  stats["gnc_iterations"] = r.gnc_iterations;
  stats["gnc_relaxation_iterations"] = r.gnc_relaxation_iterations;
  stats["inliers"] = r.inliers;
  stats["outliers"] = r.outliers;
  stats["rejected_edges"] = rejected;
  stats["edge_weights"] = r.edge_weights;
  stats["components"] = r.components;
  stats["converged"] = r.converged;
  stats["poses"] = r.graph.vertices.size();
  stats["edges"] = r.graph.edges.size();
  write_text_file_atomically(c.stats, stats.dump(2) + "\n");
}

void run(PgoCommand& c) {
  std::vector<std::filesystem::path> files(c.graphs.begin(), c.graphs.end());
  PoseGraph graph = read_g2o(files);
  std::set<char> robots;
  for (const auto& [key, pose] : graph.vertices) robots.insert(key_robot(key));
  set_options(c);
  nlohmann::json stats;
  if (robots.size() > 1 && c.robust_init) {
    const pgo::RobustInitResult init = pgo::robust_initialize(graph, c.init_options);
    spdlog::info(
        "pgo: robust initialisation placed {} of {} robots (robot {}'s frame is the world)",
        init.T_world_robot.size(), robots.size(), robot_label(init.root));
    graph = init.graph;
    c.options.initialization_weights = init.edge_weights;
    stats["initialization"] = init_json(init);
  }
  report(c, pgo::optimize_pose_graph(graph, c.options), stats);
}

void run_over_ranks(PgoCommand& c, MpiExchange& exchange) {
  const std::vector<std::filesystem::path> files(c.graphs.begin(), c.graphs.end());
  const std::vector<std::size_t> mine =
      pgo::files_of_rank(files.size(), exchange.rank(), exchange.size());
  PoseGraphShare share;
  std::string error;
  try {
    share = read_g2o_share(files, mine);
  } catch (const InputError& e) {
    error = e.what();
  }
  if (const std::string first = exchange.first_error(error); !first.empty())
    throw InputError(first);
  set_options(c);
  pgo::DistributedOptions options;
  options.mode =
      c.mpi_mode == "gather" ? pgo::DistributedMode::kGather : pgo::DistributedMode::kDistributed;
  options.pgo = c.options;
  options.init = c.init_options;
  options.robust_init = c.robust_init;
  options.file_names = c.graphs;
  const pgo::DistributedResult r = pgo::optimize_distributed(std::move(share), exchange, options);
  const nlohmann::json traffic = nlohmann::json::parse(gather_traffic_json(exchange));
  if (exchange.rank() != 0) return;
  nlohmann::json stats;
  if (r.initialized) {
    spdlog::info("pgo: robust initialisation placed {} robots (robot {}'s frame is the world)",
                 r.init.T_world_robot.size(), robot_label(r.init.root));
    stats["initialization"] = init_json(r.init);
  }
  spdlog::info("pgo: {} ranks, {} mode: {} sweeps ({} GNC) over {} colours", exchange.size(),
               c.mpi_mode, r.sweeps, r.gnc_sweeps, r.colours);
  stats["ranks"] = exchange.size();
  stats["mpi_mode"] = c.mpi_mode;
  stats["sweeps"] = r.sweeps;
  stats["gnc_sweeps"] = r.gnc_sweeps;
  stats["colours"] = r.colours;
  stats["traffic"] = traffic;
  report(c, r.pgo, stats);
}

// A distributed run: an error found on one rank alone ends every rank (MPI_Abort), since the
// others would wait for its messages forever; errors all ranks agree on end each normally.
void run_distributed(PgoCommand& c) {
  MpiExchange exchange;
  if (exchange.rank() != 0) spdlog::set_level(spdlog::level::critical);
  try {
    run_over_ranks(c, exchange);
  } catch (const InputError&) {
    throw;
  } catch (const std::exception& e) {
    spdlog::critical("rank {}: {}", exchange.rank(), e.what());
    exchange.abort(1);
  }
}

}  // namespace

void add_pgo_command(CLI::App& app, int& exit_code) {
  auto c = std::make_shared<PgoCommand>();
  CLI::App* cmd = app.add_subcommand(
      "pgo",
      "Robust pose-graph optimisation of g2o graphs (chordal cost, SE-Sync weights, GNC-TLS over "
      "loop closures; multi-robot graphs are robustly initialised first)");
  cmd->add_option("GRAPH", c->graphs, "g2o files (several: one multi-robot graph)")->required();
  cmd->add_option("-o,--output", c->output, "Optimised graph (g2o, vertices first)")->required();
  cmd->add_option("--robust", c->robust, "Outlier rejection over loop closures")
      ->check(CLI::IsMember({"gnc", "none"}))
      ->capture_default_str();
  cmd->add_option("--init", c->init, "Starting point")
      ->check(CLI::IsMember({"chordal", "vertices", "odometry"}))
      ->capture_default_str();
  cmd->add_option("--stats", c->stats,
                  "JSON summary (cost, seconds, inliers, rejected_edges, ...)");
  cmd->add_option("--inlier-probability", c->options.inlier_probability,
                  "GNC-TLS threshold: chi-square quantile (dof 6) of an edge's chordal cost")
      ->check(CLI::Range(0.5, 0.999999))
      ->capture_default_str();
  cmd->add_flag("!--no-robust-init", c->robust_init,
                "Multi-robot graphs: keep the vertices' frames (skip robust initialisation)");
  cmd->add_option("--min-inliers", c->init_options.min_inliers,
                  "Robust initialisation: inlier closures a robot pair needs")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_flag("--mpi", c->mpi,
                "Share the files out over the ranks of mpirun (contiguous blocks in the order "
                "given), rank 0 writing the outputs");
  cmd->add_option("--mpi-mode", c->mpi_mode,
                  "With --mpi: gather the graph on rank 0, or solve it distributed")
      ->check(CLI::IsMember({"distributed", "gather"}))
      ->capture_default_str();
  cmd->callback([c, &exit_code] {
    c->mpi ? run_distributed(*c) : run(*c);
    exit_code = 0;
  });
}

}  // namespace mm::app
