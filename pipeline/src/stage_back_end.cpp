// Stage "back end" (stages.h): where the robots meet.

#include <spdlog/spdlog.h>

#include "multimesh/data/stopwatch.h"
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
  ClosureRefinementConfig refinement_config = config.closure_refinement;
  refinement_config.icp.prior_translation_sigma = config.pose_graph.loop_translation_sigma;
  refinement_config.icp.prior_rotation_sigma = config.pose_graph.loop_rotation_sigma;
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
    warn_refinement_refused(stats, refinement_config.max_mean_change_chi2);
  }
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
  if (config.closure_refinement.enabled && result.pgo.inliers > 0) {
    refine_closures(inputs, config, result, times);
  }
  return result;
}

}  // namespace mm::pipeline
