// Stage "back end" (stages.h): where the robots meet.

#include <spdlog/spdlog.h>

#include "multimesh/data/stopwatch.h"
#include "multimesh/pipeline/odometry_noise.h"
#include "multimesh/pipeline/stages.h"

namespace mm::pipeline {
namespace {

BuiltPoseGraph build_graph(const RunInputs& inputs, const std::vector<RobotMap>& maps,
                           const PoseGraphNoise& noise) {
  std::vector<RobotOdometry> robots;
  for (std::size_t r = 0; r < inputs.robots.size(); ++r) {
    const RobotInput& robot = inputs.robots[r];
    robots.push_back(
        {robot.recording.id, robot.odometry, maps[r].keyframe_stamps, robot.segment_starts});
  }
  const std::filesystem::path closures_file =
      inputs.manifest.loop_closures.value_or("loop_closures.txt");
  return build_pose_graph(robots, inputs.closures, closures_file, noise);
}

void warn_refinement_refused(const ClosureRefinementStats& stats, double bound) {
  spdlog::warn(
      "closure refinement: ICP disagrees with the measured closures by more than their noise "
      "(mean chi2 {:.2f} > {:.2f}): the depth and the poses disagree (is the depth registered "
      "to the camera the trajectories are of?) or the closures' noise is understated. The "
      "closures are kept as measured",
      stats.mean_change_chi2, bound);
}

/// The kept closures re-measured by ICP; if the refinements are used, the graph is solved again.
void refine_closures(const RunInputs& inputs, const PipelineConfig& config, BackEndResult& result,
                     StageTimes& times) {
  PoseGraph refined = result.pgo.graph;
  const ClosureRefinementConfig& refinement_config = config.closure_refinement;
  const Stopwatch watch;
  result.refinement =
      refine_loop_closures(refined, result.built, inputs.closures, result.pgo.inlier,
                           inputs.manifest.robots, refinement_config);
  times.add("closure_refinement", watch.seconds());
  const ClosureRefinementStats& stats = *result.refinement;
  spdlog::info(
      "closure refinement: {} of {} kept closures re-measured by ICP (mean change {:.1f} mm, "
      "{:.3f} deg, mean chi2 {:.2f} under the closures' noise)",
      stats.refined, stats.attempted, stats.mean_translation_change * 1000,
      stats.mean_rotation_change_deg, stats.mean_change_chi2);
  if (stats.applied) {
    const Stopwatch solve;
    result.pgo = resolve_with_inliers(refined, result.pgo, config.pgo);
    times.add("pgo", solve.seconds());
  } else if (stats.refined > 0) {
    warn_refinement_refused(stats, stats.max_mean_change_chi2);
  }
}

/// The closures' graph with the registrations appended as edges.
PoseGraph graph_with_submap_edges(const BackEndResult& result,
                                  const std::vector<SubmapConstraint>& constraints) {
  PoseGraph graph = result.pgo.graph;
  graph.edges.resize(result.first_submap_edge);
  for (const SubmapConstraint& c : constraints) graph.edges.push_back(c.edge);
  return graph;
}

/// Each robot with its map and the group the robust initialisation placed it in (by its root).
std::vector<RobotFusedMap> fused_maps(const RunInputs& inputs, const std::vector<RobotMap>& maps,
                                      const RobotAlignment& alignment) {
  std::map<std::string, int> group_of_root;
  std::vector<RobotFusedMap> robots;
  for (std::size_t r = 0; r < inputs.robots.size(); ++r) {
    const std::string& id = inputs.robots[r].recording.id;
    const auto root = alignment.group_root.find(id);
    int group = -1;
    if (root != alignment.group_root.end()) {
      group = group_of_root.emplace(root->second, int(group_of_root.size())).first->second;
    }
    robots.push_back({&inputs.robots[r].recording, &maps[r].fused, group});
  }
  return robots;
}

/// The loop-closure edges whose closures came without a measured information: the ones that
/// PoseGraphNoise's assumed loop sigmas weigh.
std::vector<std::size_t> edges_of_unstated_noise(const RunInputs& inputs,
                                                 const BackEndResult& result) {
  std::vector<std::size_t> edges;
  for (std::size_t c = 0; c < result.built.edge_of_closure.size(); ++c) {
    if (!inputs.closures[result.built.closure_of_edge[c]].information) {
      edges.push_back(result.built.edge_of_closure[c]);
    }
  }
  return edges;
}

/// Measures the noise of the closures without one at the solved poses; while it exceeds what
/// they were given by more than 5 %, they are given it and the graph is solved again (at most 5
/// times). Each pass weakens the closures, so they pull the solution less and their residuals
/// grow towards their noise: the sigmas rise to the least that their residuals agree with.
void measure_closure_noise(const RunInputs& inputs, const PipelineConfig& config,
                           const pgo::PgoOptions& options, BackEndResult& result,
                           StageTimes& times) {
  const std::vector<std::size_t> edges = edges_of_unstated_noise(inputs, result);
  if (result.closure_translation_sigma == 0) {
    result.closure_translation_sigma = config.pose_graph.loop_translation_sigma;
    result.closure_rotation_sigma = config.pose_graph.loop_rotation_sigma;
  }
  for (int pass = 0; pass < 5; ++pass) {
    const ClosureNoiseEstimate estimate = estimate_closure_noise(result.pgo.graph, edges);
    if (estimate.closures == 0) return;
    result.closure_noise = estimate;
    const double sigma_t = std::max(result.closure_translation_sigma, estimate.translation_sigma);
    const double sigma_r = std::max(result.closure_rotation_sigma, estimate.rotation_sigma);
    if (sigma_t <= 1.05 * result.closure_translation_sigma &&
        sigma_r <= 1.05 * result.closure_rotation_sigma) {
      return;
    }
    result.closure_translation_sigma = sigma_t;
    result.closure_rotation_sigma = sigma_r;
    const Eigen::Matrix<double, 6, 6> information = diagonal_information(sigma_t, sigma_r);
    PoseGraph graph = result.pgo.graph;
    for (std::size_t e : edges) graph.edges[e].information = information;
    const Stopwatch solve;
    result.pgo = pgo::optimize_pose_graph(graph, options);
    times.add("pgo", solve.seconds());
  }
}

/// The id of the robot whose key character is `character`.
std::string robot_id_of(const BuiltPoseGraph& built, char character) {
  for (const auto& [id, c] : built.key_characters) {
    if (c == character) return id;
  }
  return std::string(1, character);
}

/// What the rounds measured of the odometry and of the closures without a stated noise.
void log_measured_noise(const BackEndResult& result, const PipelineConfig& config) {
  for (const OdometryNoiseScale& n : result.odometry_noise) {
    spdlog::info(
        "odometry of robot {}: lengths x {:.4f}, then {:.3f} x the assumed noise, measured "
        "against {} registrations of its keyframes, given to the {} edges they confirm",
        robot_id_of(result.built, n.robot), n.length, n.translation, n.pairs, n.confirmed.size());
  }
  if (result.closure_noise) {
    spdlog::info(
        "loop closures without a stated noise: {:.1f} mm and {:.2f} deg per axis, measured at the "
        "solved poses over {} closures; given {:.1f} mm and {:.2f} deg (assumed {:.1f} mm and "
        "{:.2f} deg)",
        result.closure_noise->translation_sigma * 1000,
        result.closure_noise->rotation_sigma * 180 / M_PI, result.closure_noise->closures,
        result.closure_translation_sigma * 1000, result.closure_rotation_sigma * 180 / M_PI,
        config.pose_graph.loop_translation_sigma * 1000,
        config.pose_graph.loop_rotation_sigma * 180 / M_PI);
  }
}

/// The last round's registrations the final solve kept and rejected, and how far it leaves the
/// kept ones from what they measured.
void count_kept_submap_edges(BackEndResult& result) {
  result.submap_edges_kept = result.submap_edges_rejected = 0;
  double translation = 0, rotation = 0;
  const PoseGraph& solved = result.pgo.graph;
  for (std::size_t e = result.first_submap_edge; e < solved.edges.size(); ++e) {
    if (!result.pgo.inlier[e]) {
      ++result.submap_edges_rejected;
      continue;
    }
    ++result.submap_edges_kept;
    const PoseGraphEdge& edge = solved.edges[e];
    const Pose solved_relative =
        solved.vertices.at(edge.from).inverse() * solved.vertices.at(edge.to);
    translation += (solved_relative.translation() - edge.measurement.translation()).norm();
    rotation += rotation_angle_between(solved_relative, edge.measurement) * 180.0 / M_PI;
  }
  if (result.submap_edges_kept > 0) {
    result.submap_translation_after = translation / double(result.submap_edges_kept);
    result.submap_rotation_after_deg = rotation / double(result.submap_edges_kept);
  }
}

/// Rounds of sub-map registration at the solved poses, each followed by the robust solve of the
/// closures and the registrations together, from the solved poses.
void register_submaps(const RunInputs& inputs, const std::vector<RobotMap>& maps,
                      const PipelineConfig& config, BackEndResult& result, StageTimes& times) {
  const std::vector<RobotFusedMap> robots = fused_maps(inputs, maps, result.alignment);
  result.first_submap_edge = result.pgo.graph.edges.size();
  pgo::PgoOptions options = config.pgo;
  options.init = pgo::Init::kVertices;
  options.initialization_weights.clear();
  // The ICP's prior on the solved relative pose is the pose graph's loop-closure noise, as the
  // closure refinement's: it holds the directions a pair of views barely constrains (a wall and
  // the floor leave one sliding direction) where the solve put them, instead of letting them slide
  // on small systematic residuals.
  SubmapRegistrationConfig registration = config.submap_registration;
  registration.icp.prior_translation_sigma = config.pose_graph.loop_translation_sigma;
  registration.icp.prior_rotation_sigma = config.pose_graph.loop_rotation_sigma;
  // The odometry edges as built, weighed by the assumed random walk: each round measures the
  // odometry's noise against these, not against the previous round's measurement.
  const PoseGraph assumed = result.pgo.graph;
  for (std::size_t round = 0; round < config.submap_registration.rounds; ++round) {
    const Stopwatch watch;
    SubmapRegistrationStats stats;
    std::vector<SubmapConstraint> constraints = register_overlapping_submaps(
        robots, result.built, result.pgo.graph, registration, config.fusion.tsdf.voxel_size, stats);
    result.submap_rounds.push_back(stats);
    spdlog::info(
        "sub-map registration, round {}: {} sub-maps, {} overlapping pairs of them, {} keyframe "
        "pairs registered, {} used ({} within one robot; mean change {:.1f} mm, {:.2f} deg; "
        "median residual {:.1f} mm)",
        round + 1, stats.submaps, stats.submap_pairs, stats.candidate_pairs, constraints.size(),
        stats.same_robot, stats.mean_translation_change * 1000, stats.mean_rotation_change_deg,
        stats.median_rms * 1000);
    if (constraints.empty()) {
      times.add("submap_registration", watch.seconds());
      break;
    }
    PoseGraph graph = graph_with_submap_edges(result, constraints);
    result.odometry_noise = measure_odometry_noise(assumed, constraints);
    set_odometry_noise(graph, assumed, result.odometry_noise);
    times.add("submap_registration", watch.seconds());
    const Stopwatch solve;
    result.pgo = pgo::optimize_pose_graph(graph, options);
    times.add("pgo", solve.seconds());
    result.submap_constraints = std::move(constraints);
    measure_closure_noise(inputs, config, options, result, times);
  }
  log_measured_noise(result, config);
  count_kept_submap_edges(result);
}

/// "a, b and c": the ids of `robots`, for a message.
std::string robot_list(const RunInputs& inputs, const std::vector<std::size_t>& robots) {
  std::string list;
  for (std::size_t k = 0; k < robots.size(); ++k) {
    if (k > 0) list += k + 1 == robots.size() ? " and " : ", ";
    list += inputs.robots[robots[k]].recording.id;
  }
  return list;
}

}  // namespace

std::vector<LoopClosure> BackEndResult::inlier_closures(
    const std::vector<NumberedClosure>& closures) const {
  std::vector<LoopClosure> kept;
  for (std::size_t c = 0; c < built.edge_of_closure.size(); ++c) {
    if (pgo.inlier[built.edge_of_closure[c]])
      kept.push_back(closures[built.closure_of_edge[c]].closure);
  }
  return kept;
}

std::vector<std::vector<std::size_t>> map_groups(const RunInputs& inputs,
                                                 const BackEndResult& back_end) {
  const RobotAlignment& alignment = back_end.alignment;
  std::map<char, std::vector<std::size_t>> by_root;  // ordered by the root's key character
  for (std::size_t r = 0; r < inputs.robots.size(); ++r) {
    const std::string& id = inputs.robots[r].recording.id;
    const auto root = alignment.group_root.find(id);
    if (root != alignment.group_root.end()) {
      by_root[back_end.built.key_characters.at(root->second)].push_back(r);
    } else {
      spdlog::warn(
          "robot {} shares no kept loop closure with any other robot: its map is written on its "
          "own (robots/{}/merged) in its own frame and left out of every merged map",
          id, id);
    }
  }
  std::vector<std::vector<std::size_t>> groups;
  for (auto& [root, robots] : by_root) groups.push_back(std::move(robots));
  for (std::size_t g = 1; g < groups.size(); ++g) {
    spdlog::warn(
        "robots {} meet each other but none of the robots of merged.ply: they get a merged map of "
        "their own ({}.ply), in robot {}'s frame",
        robot_list(inputs, groups[g]), merged_map_name(inputs, groups, g),
        inputs.robots[groups[g].front()].recording.id);
  }
  return groups;
}

std::string merged_map_name(const RunInputs& inputs,
                            const std::vector<std::vector<std::size_t>>& groups, std::size_t g) {
  return g == 0 ? "merged" : "merged_" + inputs.robots[groups[g].front()].recording.id;
}

BackEndResult run_back_end(const RunInputs& inputs, const std::vector<RobotMap>& maps,
                           const PipelineConfig& config, StageTimes& times) {
  BackEndResult result;
  Stopwatch watch;
  result.built = build_graph(inputs, maps, config.pose_graph);
  times.add("pose_graph", watch.seconds());
  watch.restart();
  result.alignment = align_robots(result.built, config.robust_init);
  times.add("robust_init", watch.seconds());
  watch.restart();
  pgo::PgoOptions options = config.pgo;
  options.initialization_weights = result.alignment.initialization_weights;
  result.pgo = pgo::optimize_pose_graph(result.alignment.graph, options);
  times.add("pgo", watch.seconds());
  // The sub-maps first: their registrations make the solve the closures' noise is measured at,
  // and the refinement then judges each closure by that noise.
  result.first_submap_edge = result.pgo.graph.edges.size();
  if (config.submap_registration.enabled) register_submaps(inputs, maps, config, result, times);
  if (config.closure_refinement.enabled && result.pgo.inliers > 0) {
    refine_closures(inputs, config, result, times);
  }
  return result;
}

}  // namespace mm::pipeline
