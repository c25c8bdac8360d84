// run_pipeline: the stages of stages.h in order, each robot's own stages robot by robot, the
// outputs written as their stage finishes, the report last.

#include "multimesh/pipeline/pipeline.h"

#include <spdlog/spdlog.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <memory>
#include <numeric>
#include <optional>

#include "multimesh/data/exchange.h"
#include "multimesh/data/io.h"
#include "multimesh/data/progress.h"
#include "multimesh/data/scratch_folder.h"
#include "multimesh/data/stopwatch.h"
#include "multimesh/pipeline/report.h"
#include "multimesh/pipeline/stages.h"
#include "outputs.h"
#include "robot_ranks.h"
#include "stage_cache.h"
#include "stage_timing.h"

namespace mm::pipeline {
namespace fs = std::filesystem;

namespace {

const std::vector<double> kNoStarts;  ///< fusions that are one TSDF have no segment starts

/// What the dataset lacks, from its images: each robot's odometry (each rank its own robots,
/// robot by robot), then on rank 0 the loop closures (the robots meet), and the closures' truth
/// where there is ground truth.
void run_front_end(RunInputs& inputs, const PipelineConfig& config, const fs::path& out,
                   StageCache& cache, StageTimes& times, Exchange& ranks) {
  const std::optional<loops::LoopDetection> detection = run_robot_front_ends(
      inputs, needs_detection(inputs, config.frontend), config, cache, times, ranks);
  if (ranks.rank() != 0) return;
  if (detection) add_detected_closures(inputs, *detection);
  if (inputs.closure_truth.size() != inputs.closures.size() && inputs.all_robots_have_truth()) {
    inputs.closure_truth = judge_closures_by_truth(inputs);
  }
  timed(times, "write", [&] { write_front_end_outputs(out, inputs); });
}

/// Whether the evaluation fuses every robot at its true poses (its reference fusion).
bool fuses_at_true_poses(const RunInputs& inputs, const PipelineConfig& config) {
  return config.evaluation.groundtruth_fusion && inputs.all_robots_have_truth() &&
         inputs.manifest.ground_truth_mesh.has_value();
}

/// The fusion at true poses is a reference for the geometric figures alone: fused without colour,
/// it has the same surface (colour does not enter the distances or weights) for less work.
PipelineConfig geometry_only(const PipelineConfig& config) {
  PipelineConfig geometry = config;
  geometry.fusion.tsdf.integrate_color = false;
  return geometry;
}

/// Per robot, its data alone (each rank its own robots): the odometry-frame map, written as
/// robots/<id>/mesh_odometry if config.output.robot_meshes. With a `truth_rider`, each robot's
/// frames are fused at its true poses too as they are read (RidingFusion). Rank 0 gets every
/// robot's map; the other ranks none.
std::vector<RobotMap> map_robots(const RunInputs& inputs, const PipelineConfig& config,
                                 const fs::path& out, StageCache& cache, StageTimes& times,
                                 RidingFusion* truth_rider, Exchange& ranks) {
  std::vector<FusedMap> all = fuse_robots(inputs, config, cache, times, truth_rider, ranks);
  std::vector<RobotMap> maps;
  for (std::size_t r = 0; r < all.size(); ++r) {
    const RobotInput& robot = inputs.robots[r];
    maps.push_back(robot_map(robot, std::move(all[r]), config));
    if (!config.output.robot_meshes) continue;
    timed(times, "write", [&] {
      create_folder(out / "robots" / robot.recording.id);
      write_robot_mesh(out / "robots" / robot.recording.id / "mesh_odometry",
                       whole_mesh(maps.back().fused), config.output);
    });
  }
  return maps;
}

/// Per robot again: the optimised trajectory and the deformation of its sub-maps (the deformed
/// mesh written whole as robots/<id>/mesh_corrected if config.output.robot_meshes).
std::vector<RobotCorrection> correct_robots(const RunInputs& inputs,
                                            const std::vector<RobotMap>& maps,
                                            const BackEndResult& back_end,
                                            const PipelineConfig& config, const fs::path& out,
                                            StageTimes& times) {
  std::vector<RobotCorrection> corrections;
  Progress progress("deformation", inputs.robots.size(), "robots");
  for (std::size_t r = 0; r < inputs.robots.size(); ++r) {
    corrections.push_back(correct_robot(inputs.robots[r], maps[r], back_end, config));
    times.add("deformation", corrections.back().deformation.seconds);
    progress.advance();
    if (!config.output.robot_meshes) continue;
    const TriangleMesh deformed = timed(times, "deformation", [&] {
      return deformed_mesh(maps[r].fused, corrections.back().deformation);
    });
    timed(times, "write", [&] {
      write_robot_mesh(out / "robots" / inputs.robots[r].recording.id / "mesh_corrected", deformed,
                       config.output);
    });
  }
  progress.finish();
  return corrections;
}

/// One merged map per group of robots that met (map_groups), written as merged_map_name's file,
/// and the corrected map of each robot in no group, merged on its own and written in its own
/// frame as robots/<id>/merged.
MergedMaps merge_groups(const RunInputs& inputs, const std::vector<RobotMap>& maps,
                        const std::vector<RobotCorrection>& corrections,
                        const BackEndResult& back_end, const PipelineConfig& config,
                        const fs::path& out, StageTimes& times) {
  MergedMaps merged;
  merged.groups = map_groups(inputs, back_end);
  for (std::size_t g = 0; g < merged.groups.size(); ++g) {
    const Stopwatch watch;
    merged.meshes.push_back(timed(times, "merge", [&] {
      return merge_corrected_maps(inputs, maps, corrections, merged.groups[g], config);
    }));
    merged.seconds.push_back(watch.seconds());
    timed(times, "write", [&] {
      write_mesh_formats(out / merged_map_name(inputs, merged.groups, g), merged.meshes.back(),
                         config.output);
    });
  }
  for (std::size_t r = 0; r < inputs.robots.size(); ++r) {
    if (merged.group_of(r)) continue;
    const TriangleMesh& lone = merged.lone[r] = timed(times, "merge", [&] {
      return merge_corrected_maps(inputs, maps, corrections, {r}, config);
    });
    timed(times, "write", [&] {
      const fs::path dir = out / "robots" / inputs.robots[r].recording.id;
      create_folder(dir);
      write_mesh_formats(dir / "merged", lone, config.output);
    });
  }
  return merged;
}

/// Each robot's sub-maps fused as they lie in its odometry frame (uncorrected_map): the map before
/// correction, for the renders and the evaluation.
std::vector<TriangleMesh> uncorrected_maps(const RunInputs& inputs,
                                           const std::vector<RobotMap>& maps,
                                           const PipelineConfig& config, StageTimes& times) {
  std::vector<TriangleMesh> uncorrected;
  for (std::size_t r = 0; r < inputs.robots.size(); ++r) {
    uncorrected.push_back(timed(times, "uncorrected_map", [&] {
      return uncorrected_map(inputs.robots[r], maps[r], config);
    }));
  }
  return uncorrected;
}

/// The robots `robots` fused again together into one TSDF at `poses_of(r)` (fuse_recordings), as
/// fusion `stage` ("groundtruth_fusion" or "reintegration", also its entry in `times`), or the map
/// an earlier run stored under the same key (in the cache's folder named by the robots, "a+b+c"),
/// or the same fusion made `ridden` along with the first reading of the frames (RidingFusion).
template <typename Poses>
TriangleMesh fused_reference(const RunInputs& inputs, const std::vector<std::size_t>& robots,
                             Poses&& poses_of, const PipelineConfig& config,
                             const std::string& stage, const std::string& what, StageCache& cache,
                             StageTimes& times, std::optional<FusedMap> ridden = std::nullopt) {
  std::vector<PosedRecording> recordings;
  std::string key, id;
  for (std::size_t r : robots) {
    const RobotInput& robot = inputs.robots[r];
    recordings.push_back({&robot.recording, &poses_of(r)});
    key += cache.fusion_key(robot.recording, stage, poses_of(r), kNoStarts, config) + ",";
    id += (id.empty() ? "" : "+") + robot.recording.id;
  }
  if (std::optional<FusedMap> stored = cache.load_fused_map(id, stage, key)) {
    return std::move(stored->mesh);
  }
  FusedMap fused =
      ridden ? std::move(*ridden)
             : fuse_recordings(recordings, config.fusion, "fusion " + id + " (" + what + ")");
  times.add(stage, fused.integrate_seconds + fused.read_wait_seconds + fused.mesh_seconds);
  cache.store_fused_map(id, stage, key, fused);
  return std::move(fused.mesh);
}

/// The optional ground-truth figures: trajectories, then meshes (with their reference fusion).
void evaluate_run(const RunInputs& inputs, const std::vector<TriangleMesh>& uncorrected,
                  const std::vector<RobotCorrection>& corrections, const MergedMaps& merged,
                  const std::optional<TriangleMesh>& reintegrated,
                  std::optional<FusedMap> ridden_truth_fusion, const PipelineConfig& config,
                  const fs::path& out, StageCache& cache, StageTimes& times, RunRecord& record) {
  if (!inputs.all_robots_have_truth()) return;
  record.trajectories = timed(times, "evaluation", [&] {
    return evaluate_trajectories(inputs, corrections, merged.groups);
  });
  if (!inputs.manifest.ground_truth_mesh) return;
  std::optional<TriangleMesh> truth_fusion;
  if (fuses_at_true_poses(inputs, config)) {
    std::vector<std::size_t> every_robot(inputs.robots.size());
    std::iota(every_robot.begin(), every_robot.end(), 0);
    truth_fusion = fused_reference(
        inputs, every_robot,
        [&](std::size_t r) -> const Trajectory& { return *inputs.robots[r].truth; },
        geometry_only(config), "groundtruth_fusion", "ground truth", cache, times,
        std::move(ridden_truth_fusion));
    timed(times, "write",
          [&] { write_mesh(out / "merged_groundtruth_fusion.ply", *truth_fusion); });
  }
  record.meshes = timed(times, "evaluation", [&] {
    const TriangleMesh reference = read_mesh(*inputs.manifest.ground_truth_mesh);
    MapsToEvaluate evaluated;
    for (const TriangleMesh& m : uncorrected) evaluated.odometry_meshes.push_back(&m);
    evaluated.merged = &merged.meshes.front();
    evaluated.truth_fusion = truth_fusion ? &*truth_fusion : nullptr;
    evaluated.reintegrated = reintegrated ? &*reintegrated : nullptr;
    return evaluate_meshes(inputs, reference, evaluated, record.trajectories->joint_alignment,
                           config.evaluation);
  });
}

RunSummary summary_of(const RunRecord& record) {
  RunSummary s;
  s.seconds = record.seconds;
  s.loop_closures = static_cast<int>(record.graph.closures_used);
  s.inliers = record.graph.inliers;
  s.outliers = record.graph.outliers;
  if (record.trajectories) {
    s.ate_before_rmse = record.trajectories->ate_before_rmse;
    s.ate_after_rmse = record.trajectories->ate_after.rmse;
  }
  if (const auto& m = record.meshes) {
    s.accuracy_before = m->before.accuracy_mean_m;
    s.accuracy_after = m->after.accuracy_mean_m;
    s.completeness_before = m->before.completeness;
    s.completeness_after = m->after.completeness;
    if (m->truth_fusion) s.accuracy_groundtruth_fusion = m->truth_fusion->accuracy_mean_m;
    if (m->truth_fusion) s.completeness_groundtruth_fusion = m->truth_fusion->completeness;
    if (m->reintegrated) s.accuracy_reintegrated = m->reintegrated->accuracy_mean_m;
    if (m->reintegrated) s.completeness_reintegrated = m->reintegrated->completeness;
  }
  s.line = summary_line(record);
  return s;
}

}  // namespace

RunSummary run_pipeline(const fs::path& dataset_dir, const fs::path& out,
                        const PipelineConfig& config, bool resume) {
  SingleProcess one;
  return run_pipeline(dataset_dir, out, config, resume, one);
}

RunSummary run_pipeline(const fs::path& dataset_dir, const fs::path& out,
                        const PipelineConfig& config, bool resume, Exchange& ranks) {
  const Stopwatch run_watch;
  check_config(config, "config");
  std::unique_ptr<tbb::global_control> threads;
  if (config.threads > 0) {
    threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                    config.threads);
  }
  StageTimes times;
  const bool writes_out = ranks.rank() == 0;
  std::optional<ScratchFolder> scratch;
  if (writes_out) {
    create_folder(out);
    write_text_file_atomically(out / "config.yaml", config_to_yaml(config));
  } else {
    scratch.emplace("rank" + std::to_string(ranks.rank()));
  }

  RunInputs inputs;
  ranks.set_stage("load");
  on_every_rank(ranks, [&] {
    inputs = timed(times, "load", [&] {
      return load_run_inputs(dataset_dir, config.frontend, ranks.rank(), ranks.size());
    });
  });
  // A rank other than 0 keeps its robots' stages in its scratch folder until rank 0 has them.
  StageCache cache(writes_out ? out / "stages" : scratch->path() / "stages", resume && writes_out);
  run_front_end(inputs, config, out, cache, times, ranks);
  // The reference fusion at true poses rides along with the first reading of the frames. Not
  // when resuming: a stored fusion, read instead of fused, gives it no frames. Nor over several
  // processes: it is one TSDF of every robot, fused in their order, which rank 0 fuses alone.
  std::optional<RidingFusion> truth_rider;
  if (!resume && ranks.size() == 1 && fuses_at_true_poses(inputs, config)) {
    truth_rider.emplace(geometry_only(config).fusion);
  }
  std::vector<RobotMap> maps =
      map_robots(inputs, config, out, cache, times, truth_rider ? &*truth_rider : nullptr, ranks);
  RunRecord record;
  record.ranks = ranks.size();
  if (ranks.size() > 1) {
    ranks.set_stage("report");
    record.traffic_json = gather_traffic_json(ranks);
  }
  if (!writes_out) {
    RunSummary done;
    done.line = "rank " + std::to_string(ranks.rank()) + ": its robots' stages went to rank 0";
    return done;
  }
  std::optional<FusedMap> ridden_truth_fusion;
  if (truth_rider && truth_rider->complete()) ridden_truth_fusion = truth_rider->finish();
  truth_rider.reset();  // its TSDF
  const BackEndResult back_end = run_back_end(inputs, maps, config, times);
  const std::vector<RobotCorrection> corrections =
      correct_robots(inputs, maps, back_end, config, out, times);
  timed(times, "write", [&] { write_back_end_outputs(out, inputs, back_end, corrections); });
  const MergedMaps merged = merge_groups(inputs, maps, corrections, back_end, config, out, times);

  // The first group's robots fused again at their optimised poses: what the merge is measured by.
  std::optional<TriangleMesh> reintegrated;
  if (config.reintegrate && !merged.groups.empty()) {
    reintegrated = fused_reference(
        inputs, merged.groups.front(),
        [&](std::size_t r) -> const Trajectory& { return corrections[r].frames_corrected; }, config,
        "reintegration", "optimised poses", cache, times);
    timed(times, "write", [&] { write_mesh(out / "merged_reintegrated.ply", *reintegrated); });
  }

  const bool evaluates_meshes =
      inputs.all_robots_have_truth() && inputs.manifest.ground_truth_mesh.has_value();
  std::vector<TriangleMesh> uncorrected;
  if (config.render.enabled || evaluates_meshes) {
    uncorrected = uncorrected_maps(inputs, maps, config, times);
  }
  evaluate_run(inputs, uncorrected, corrections, merged, reintegrated,
               std::move(ridden_truth_fusion), config, out, cache, times, record);
  if (config.render.enabled) {
    record.render = timed(times, "render", [&] {
      return render_run(inputs, std::move(uncorrected), corrections, merged,
                        reintegrated ? &*reintegrated : nullptr, config.render, out);
    });
  }

  record.dataset = inputs.manifest.manifest_path.string();
  record.name = inputs.manifest.name;
  record.output = out.string();
  record.reintegrated = reintegrated.has_value();
  if (reintegrated) {
    // What the reintegration replaces: the first group's deformation and merge, no other's.
    for (std::size_t r : merged.groups.front()) {
      record.first_group_deformation_seconds += corrections[r].deformation.seconds;
    }
    record.first_group_merge_seconds = merged.seconds.front();
  }
  for (std::size_t r = 0; r < inputs.robots.size(); ++r) {
    record.robots.push_back(robot_record(inputs.robots[r], maps[r], corrections[r], back_end));
    const std::optional<std::size_t> g = merged.group_of(r);
    record.robots.back().merged_map = g ? merged_map_name(inputs, merged.groups, *g) : "";
  }
  record.graph = graph_record(inputs, back_end);
  record.reused_stages = cache.reused();
  times.add("stage_cache", cache.seconds());
  times.add("total", run_watch.seconds());
  record.seconds = times.all();
  write_text_file_atomically(out / "report.json", report_json(record));
  if (!config.output.keep_stages) cache.remove();
  return summary_of(record);
}

}  // namespace mm::pipeline
