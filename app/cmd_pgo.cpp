// `multimesh pgo GRAPH.g2o [MORE.g2o ...] -o OUT.g2o`: robust pose-graph optimisation (seed section
// 3.1). A multi-robot graph (GTSAM symbol keys of more than one robot) is first robustly
// initialised (equations 4-6) into the lowest robot's frame.

#include <spdlog/spdlog.h>

#include <Eigen/Geometry>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>

#include "commands.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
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

void run(PgoCommand& c) {
  std::vector<std::filesystem::path> files(c.graphs.begin(), c.graphs.end());
  PoseGraph graph = read_g2o(files);
  std::set<char> robots;
  for (const auto& [key, pose] : graph.vertices) robots.insert(key_robot(key));
  c.options.robust = c.robust == "none" ? pgo::Robust::kNone : pgo::Robust::kGnc;
  c.options.init = c.init == "vertices"   ? pgo::Init::kVertices
                   : c.init == "odometry" ? pgo::Init::kOdometry
                                          : pgo::Init::kChordal;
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
  const pgo::PgoResult r = pgo::optimize_pose_graph(graph, c.options);
  write_g2o(c.output, r.graph);

  nlohmann::json rejected = nlohmann::json::array();
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    if (graph.edges[e].kind == EdgeKind::kLoopClosure && !r.inlier[e]) {
      rejected.push_back({graph.edges[e].from, graph.edges[e].to});
    }
  }
  spdlog::info(
      "pgo: {} poses, {} edges; cost {:.6g} (from {:.6g}); {} loop closures kept, {} rejected; "
      "{} LM + {} Newton iterations, {} GNC steps; {:.2f} s",
      graph.vertices.size(), graph.edges.size(), r.cost, r.initial_cost, r.inliers, r.outliers,
      r.iterations, r.newton_iterations, r.gnc_iterations, r.seconds);
  if (!c.stats.empty()) {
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
    stats["poses"] = graph.vertices.size();
    stats["edges"] = graph.edges.size();
    write_text_file_atomically(c.stats, stats.dump(2) + "\n");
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
  cmd->callback([c, &exit_code] {
    run(*c);
    exit_code = 0;
  });
}

}  // namespace mm::app
