// The whole run, stage by stage. Each robot's fusion, meshing and deformation is a call on that
// robot's data alone (robot_stages.h); robots meet in the back end (graph, placement, PGO).

#include "multimesh/pipeline/pipeline.h"

#include <spdlog/spdlog.h>
#include <tbb/global_control.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "multimesh/data/dataset.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/progress.h"
#include "multimesh/deform/merge.h"
#include "multimesh/pgo/optimize.h"
#include "multimesh/pipeline/closure_refinement.h"
#include "multimesh/pipeline/evaluation.h"
#include "multimesh/pipeline/pose_graph_builder.h"
#include "multimesh/pipeline/robot_alignment.h"
#include "multimesh/pipeline/robot_stages.h"
#include "multimesh/pipeline/trajectory_correction.h"
#include "renders.h"

namespace mm::pipeline {
namespace fs = std::filesystem;
using json = nlohmann::json;

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

/// Wall time per stage, summed over calls.
class StageTimer {
 public:
  void add(const std::string& stage, double seconds) { seconds_[stage] += seconds; }
  template <typename F>
  auto time(const std::string& stage, F&& body) {
    const auto start = Clock::now();
    spdlog::info("stage {}", stage);
    if constexpr (std::is_void_v<decltype(body())>) {
      body();
      add(stage, seconds_since(start));
    } else {
      auto result = body();
      add(stage, seconds_since(start));
      return result;
    }
  }
  const std::map<std::string, double>& seconds() const { return seconds_; }

 private:
  std::map<std::string, double> seconds_;
};

void create_folder(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw OutputError(dir, "cannot create the folder: " + ec.message());
}

/// Everything the run knows about one robot.
struct RobotState {
  const RobotRecording* recording = nullptr;
  Trajectory odometry;              ///< T_odom_camera, as read
  std::optional<Trajectory> truth;  ///< T_world_camera, as read
  Trajectory frames_odometry;       ///< odometry at every depth stamp with a pose
  Trajectory frames_corrected;      ///< optimised, world frame, same stamps
  FusedMap fused;                   ///< in the odometry frame
  std::vector<double> keyframe_stamps;
  DeformedMap deformed;
  std::optional<FusedMap> reintegrated;
  std::optional<FusedMap> truth_fused;
  Pose T_world_odom = Pose::Identity();  ///< robust initial placement
};

void write_mesh_formats(const fs::path& stem, const TriangleMesh& mesh, const OutputConfig& out,
                        std::vector<std::string>* written = nullptr) {
  if (out.ply) write_mesh(fs::path(stem.string() + ".ply"), mesh);
  if (out.obj) write_mesh(fs::path(stem.string() + ".obj"), mesh);
  if (written) written->push_back(stem.filename().string());
}

/// The robot's mesh file stem: PLY if written, else OBJ (config says which).
void write_robot_mesh(const fs::path& stem, const TriangleMesh& mesh, const OutputConfig& out) {
  write_mesh(fs::path(stem.string() + (out.ply ? ".ply" : ".obj")), mesh);
}

/// loop_closures_truth.txt of a synthetic dataset (beside loop_closures.txt): the inlier flag of
/// each closure, in file order. Empty if the file is absent or does not match.
std::vector<int> read_closure_truth_flags(const fs::path& closures_file, std::size_t count) {
  const fs::path file = closures_file.parent_path() / "loop_closures_truth.txt";
  std::ifstream in(file);
  std::vector<int> flags;
  if (!in) return flags;
  std::string line;
  while (std::getline(in, line)) {
    const std::size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream fields(line);
    std::vector<std::string> tokens;
    for (std::string t; fields >> t;) tokens.push_back(t);
    if (tokens.size() != 12) return {};
    flags.push_back(tokens.back() == "1" ? 1 : 0);
  }
  if (flags.size() != count) return {};
  return flags;
}

json ate_json(const AteFigures& a) {
  return {{"rmse_m", a.rmse}, {"mean_m", a.mean}, {"max_m", a.max}, {"pairs", a.pairs}};
}
json mesh_json(const MeshFigures& m) {
  return {{"accuracy_mean_m", m.accuracy_mean_m},
          {"accuracy_median_m", m.accuracy_median_m},
          {"completeness", m.completeness},
          {"triangles", m.map_triangles}};
}
json residual_json(const ResidualFigures& r) {
  return {{"pixels", r.pixels},
          {"median_abs_depth_residual_m", r.median_abs_residual_m},
          {"inlier_ratio_3cm", r.inlier_ratio_3cm}};
}

TriangleMesh merged_of(const std::vector<TriangleMesh>& meshes, bool by_robot) {
  deform::MergeOptions options;
  options.color_by_robot = by_robot;
  return deform::merge_robot_meshes(meshes, options);
}

}  // namespace

RunSummary run_pipeline(const fs::path& dataset_dir, const fs::path& out,
                        const PipelineConfig& config) {
  const auto run_start = Clock::now();
  check_config(config, "config");
  std::unique_ptr<tbb::global_control> threads;
  if (config.threads > 0) {
    threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                    config.threads);
  }
  deform::DeformationOptions deformation = config.deformation;
  deformation.num_threads = config.threads;
  // Fusion with true or optimised poses has no drift to keep apart: one TSDF per robot.
  FusionConfig one_map = config.fusion;
  one_map.submap_length = 0;

  StageTimer timer;
  RunSummary summary;
  json report;
  create_folder(out);
  write_text_file_atomically(out / "config.yaml", config_to_yaml(config));

  // ---- load
  const DatasetManifest manifest = timer.time("load", [&] { return load_dataset(dataset_dir); });
  if (manifest.robots.empty())
    throw InputError(manifest.manifest_path, "the dataset has no robots");
  std::vector<RobotState> robots(manifest.robots.size());
  timer.time("load", [&] {
    for (std::size_t r = 0; r < robots.size(); ++r) {
      RobotState& s = robots[r];
      s.recording = &manifest.robots[r];
      if (s.recording->groundtruth) s.truth = read_tum_trajectory(*s.recording->groundtruth);
      if (s.recording->odometry) {
        s.odometry = read_tum_trajectory(*s.recording->odometry);
      } else if (s.truth) {
        spdlog::warn("robot {} has no odometry: its ground truth stands in for it",
                     s.recording->id);
        s.odometry = *s.truth;
      } else {
        throw InputError(manifest.manifest_path,
                         "robot '" + s.recording->id + "' has neither odometry nor groundtruth");
      }
      s.frames_odometry = poses_at_depth_stamps(*s.recording, s.odometry);
      if (s.frames_odometry.empty()) {
        throw InputError(manifest.manifest_path,
                         "robot '" + s.recording->id + "': no depth frame has an odometry pose");
      }
    }
  });

  // ---- front end, per robot: its own data only.
  for (RobotState& s : robots) {
    const std::string& id = s.recording->id;
    s.fused = fuse_robot(*s.recording, s.odometry, config.fusion, "fusion " + id + " (odometry)");
    timer.add("fusion", s.fused.integrate_seconds);
    timer.add("meshing", s.fused.mesh_seconds);
    s.keyframe_stamps = choose_keyframes(s.odometry, s.fused.fused_stamps, config.keyframes);
    spdlog::info(
        "robot {}: {} frames fused, {} skipped, {} sub-maps, {} keyframes, mesh {} triangles", id,
        s.fused.fused_stamps.size(), s.fused.frames_skipped, s.fused.submaps.size(),
        s.keyframe_stamps.size(), s.fused.mesh.num_triangles());
    timer.time("write", [&] {
      create_folder(out / "robots" / id);
      write_robot_mesh(out / "robots" / id / "mesh_odometry", s.fused.mesh, config.output);
    });
  }

  // ---- back end: the robots meet here.
  std::vector<NumberedClosure> closures;
  fs::path closures_file = manifest.loop_closures.value_or(fs::path("loop_closures.txt"));
  const BuiltPoseGraph built = timer.time("pose_graph", [&] {
    if (manifest.loop_closures) closures = read_numbered_closures(*manifest.loop_closures);
    std::vector<RobotOdometry> inputs;
    for (const RobotState& s : robots) {
      inputs.push_back({s.recording->id, s.odometry, s.keyframe_stamps});
    }
    return build_pose_graph(inputs, closures, closures_file, config.pose_graph);
  });
  const RobotAlignment alignment =
      timer.time("robust_init", [&] { return align_robots(built, config.robust_init); });
  for (RobotState& s : robots) s.T_world_odom = alignment.T_world_odom.at(s.recording->id);

  pgo::PgoResult pgo_result = timer.time("pgo", [&] {
    pgo::PgoOptions options = config.pgo;
    options.initialization_weights = alignment.initialization_weights;
    return pgo::optimize_pose_graph(alignment.graph, options);
  });
  std::optional<ClosureRefinementStats> refinement;
  if (config.closure_refinement.enabled && pgo_result.inliers > 0) {
    PoseGraph refined = pgo_result.graph;
    ClosureRefinementConfig refinement_config = config.closure_refinement;
    refinement_config.icp.prior_translation_sigma = config.pose_graph.loop_translation_sigma;
    refinement_config.icp.prior_rotation_sigma = config.pose_graph.loop_rotation_sigma;
    refinement = timer.time("closure_refinement", [&] {
      return refine_loop_closures(refined, built, closures, pgo_result.inlier, manifest.robots,
                                  refinement_config);
    });
    spdlog::info(
        "closure refinement: {} of {} kept closures re-measured by ICP (mean change {:.1f} mm, "
        "{:.3f} deg, mean chi2 {:.2f} under the closures' noise)",
        refinement->refined, refinement->attempted, refinement->mean_translation_change * 1000,
        refinement->mean_rotation_change_deg, refinement->mean_change_chi2);
    if (refinement->applied) {
      pgo_result =
          timer.time("pgo", [&] { return resolve_with_inliers(refined, pgo_result, config.pgo); });
    } else if (refinement->refined > 0) {
      spdlog::warn(
          "closure refinement: ICP disagrees with the measured closures by more than their noise "
          "(mean chi2 {:.2f} > {:.2f}): the depth and the poses disagree (is the depth registered "
          "to the camera the trajectories are of?) or the closures' noise is understated. The "
          "closures are kept as measured",
          refinement->mean_change_chi2, refinement_config.max_mean_change_chi2);
    }
  }
  summary.loop_closures = static_cast<int>(built.closure_of_edge.size());
  summary.inliers = pgo_result.inliers;
  summary.outliers = pgo_result.outliers;

  timer.time("correction", [&] {
    for (RobotState& s : robots) {
      std::vector<NodeCorrection> nodes;
      for (const GraphNode& n : built.nodes.at(s.recording->id)) {
        nodes.push_back({n.stamp, n.T_odom_camera, pgo_result.graph.vertices.at(n.key)});
      }
      s.frames_corrected = TrajectoryCorrection(std::move(nodes)).correct(s.frames_odometry);
    }
  });
  timer.time("write", [&] {
    create_folder(out / "trajectories");
    for (const RobotState& s : robots) {
      write_tum_trajectory(out / "trajectories" / (s.recording->id + ".txt"), s.frames_corrected);
    }
    write_g2o(out / "pose_graph.g2o", pgo_result.graph);
    std::vector<LoopClosure> inliers;
    for (std::size_t c = 0; c < built.edge_of_closure.size(); ++c) {
      if (pgo_result.inlier[built.edge_of_closure[c]]) {
        inliers.push_back(closures[built.closure_of_edge[c]].closure);
      }
    }
    write_loop_closures(out / "loop_closures_inliers.txt", inliers);
  });

  // ---- per robot again: deformation onto the optimised trajectory (its own data and poses only).
  {
    Progress progress("deformation", robots.size(), "robots");
    for (RobotState& s : robots) {
      std::vector<deform::Keyframe> keyframes;
      for (const GraphNode& n : built.nodes.at(s.recording->id)) {
        if (!n.keyframe) continue;
        keyframes.push_back({n.stamp, n.T_odom_camera, pgo_result.graph.vertices.at(n.key)});
      }
      s.deformed = deform_robot(s.fused, keyframes, s.recording->camera, deformation);
      timer.add("deformation", s.deformed.seconds);
      timer.time("write", [&] {
        write_robot_mesh(out / "robots" / s.recording->id / "mesh_corrected", s.deformed.mesh,
                         config.output);
      });
      progress.advance();
    }
    progress.finish();
  }
  std::vector<TriangleMesh> corrected_meshes, before_meshes;
  for (const RobotState& s : robots) {
    corrected_meshes.push_back(s.deformed.mesh);
    before_meshes.push_back(transformed(s.fused.mesh, s.T_world_odom));
  }
  const TriangleMesh merged =
      timer.time("merge", [&] { return merged_of(corrected_meshes, false); });
  timer.time("write", [&] { write_mesh_formats(out / "merged", merged, config.output); });

  // ---- the exact reference: re-fusing with the optimised poses.
  std::optional<TriangleMesh> reintegrated_merged;
  if (config.reintegrate) {
    std::vector<TriangleMesh> meshes;
    for (RobotState& s : robots) {
      s.reintegrated =
          fuse_robot(*s.recording, s.frames_corrected, one_map, "reintegration " + s.recording->id);
      timer.add("reintegration", s.reintegrated->integrate_seconds + s.reintegrated->mesh_seconds);
      meshes.push_back(s.reintegrated->mesh);
    }
    reintegrated_merged = merged_of(meshes, false);
    timer.time("write", [&] { write_mesh(out / "merged_reintegrated.ply", *reintegrated_merged); });
  }

  // ---- renders: the map before (odometry meshes at the robust placement) and after correction.
  json render_report;
  if (config.render.enabled) {
    timer.time("render", [&] {
      const TriangleMesh before_merged = merged_of(before_meshes, false);
      std::map<std::string, Trajectory> poses_before, poses_after;
      std::vector<RobotRecording> recordings;
      for (const RobotState& s : robots) {
        std::vector<StampedPose> placed;
        for (const StampedPose& p : s.frames_odometry.poses()) {
          placed.push_back({p.timestamp, s.T_world_odom * p.pose});
        }
        poses_before[s.recording->id] = Trajectory(std::move(placed));
        poses_after[s.recording->id] = s.frames_corrected;
        recordings.push_back(*s.recording);
      }
      const ConsistencyFigures consistency = render_consistency(
          recordings, before_merged, poses_before, merged, poses_after, config.render, out);
      const TriangleMesh before_robots = merged_of(before_meshes, true);
      const TriangleMesh after_robots = merged_of(corrected_meshes, true);
      // The world frame is the first robot's odometry frame: its up is the cameras' mean up (-y of
      // an optical frame), which holds for robots that look roughly level.
      Eigen::Vector3d up = Eigen::Vector3d::Zero();
      for (const RobotState& s : robots) {
        for (const StampedPose& p : s.frames_corrected.poses()) up -= p.pose.rotation().col(1);
      }
      if (up.norm() < 1e-9) up = Eigen::Vector3d::UnitZ();
      const std::vector<std::string> overviews =
          render_overviews({{"after_by_robot", &after_robots},
                            {"before_by_robot", &before_robots},
                            {"after_color", &merged}},
                           up.normalized(), config.render, out);
      json per_robot;
      for (const auto& [id, f] : consistency.before) {
        per_robot[id] = {{"before", residual_json(f)},
                         {"after", residual_json(consistency.after.at(id))}};
      }
      render_report = {{"consistency_before", residual_json(consistency.before_all)},
                       {"consistency_after", residual_json(consistency.after_all)},
                       {"consistency_per_robot", per_robot},
                       {"consistency_images", consistency.images},
                       {"overviews", overviews}};
    });
  }

  // ---- evaluation against ground truth, where the dataset has it.
  json evaluation;
  Pose joint_alignment = Pose::Identity();
  const bool all_truth =
      std::all_of(robots.begin(), robots.end(), [](const RobotState& s) { return bool(s.truth); });
  if (all_truth) {
    timer.time("evaluation", [&] {
      MatchedPositions all_after;
      double sum_sq_before = 0;
      std::size_t pairs_before = 0;
      std::vector<MatchedPositions> after_per_robot;
      json per_robot;
      for (const RobotState& s : robots) {
        const MatchedPositions before = match_positions(s.frames_odometry, *s.truth);
        const AteFigures ate_before = ate(before, align_rigid(before));
        sum_sq_before += ate_before.rmse * ate_before.rmse * double(ate_before.pairs);
        pairs_before += ate_before.pairs;
        after_per_robot.push_back(match_positions(s.frames_corrected, *s.truth));
        all_after.append(after_per_robot.back());
        per_robot[s.recording->id]["ate_before_aligned_alone"] = ate_json(ate_before);
      }
      const Pose joint = align_rigid(all_after);
      joint_alignment = joint;
      const AteFigures ate_after = ate(all_after, joint);
      for (std::size_t r = 0; r < robots.size(); ++r) {
        per_robot[robots[r].recording->id]["ate_after_joint_alignment"] =
            ate_json(ate(after_per_robot[r], joint));
      }
      const double ate_before_rmse = pairs_before ? std::sqrt(sum_sq_before / pairs_before) : 0;
      summary.ate_before_rmse = ate_before_rmse;
      summary.ate_after_rmse = ate_after.rmse;
      evaluation["ate_before_rmse_m"] = ate_before_rmse;
      evaluation["ate_after_rmse_m"] = ate_after.rmse;
      evaluation["ate_after_over_before"] =
          ate_before_rmse > 0 ? ate_after.rmse / ate_before_rmse : 0;
      evaluation["ate_after"] = ate_json(ate_after);
      evaluation["per_robot"] = per_robot;
    });

    if (config.evaluation.groundtruth_fusion && manifest.ground_truth_mesh) {
      for (RobotState& s : robots) {
        s.truth_fused = fuse_robot(*s.recording, *s.truth, one_map,
                                   "fusion " + s.recording->id + " (ground truth)");
        timer.add("groundtruth_fusion",
                  s.truth_fused->integrate_seconds + s.truth_fused->mesh_seconds);
      }
    }

    if (manifest.ground_truth_mesh) {
      timer.time("evaluation", [&] {
        const TriangleMesh reference_mesh = read_mesh(*manifest.ground_truth_mesh);
        const ReferenceSurface reference(reference_mesh, config.evaluation.sample_spacing);
        const double threshold = config.evaluation.completeness_threshold;
        // Before: each odometry map placed by its robot's first true pose.
        std::vector<TriangleMesh> placed;
        for (const RobotState& s : robots) {
          const StampedPose* first = nullptr;
          for (const StampedPose& p : s.frames_odometry.poses()) {
            if (s.truth->at(p.timestamp)) {
              first = &p;
              break;
            }
          }
          if (!first) continue;
          const Pose T = *s.truth->at(first->timestamp) * first->pose.inverse();
          placed.push_back(transformed(s.fused.mesh, T));
        }
        // After: the world frame put on the truth by the one rigid alignment of all robots'
        // optimised trajectories that the ATE uses (the optimisation's gauge is arbitrary).
        const Pose anchor = joint_alignment;
        Progress progress("evaluation: mesh metrics", 4, "maps");
        const MeshFigures before = reference.figures(merged_of(placed, false), threshold);
        progress.advance();
        const MeshFigures after = reference.figures(transformed(merged, anchor), threshold);
        progress.advance();
        summary.accuracy_before = before.accuracy_mean_m;
        summary.accuracy_after = after.accuracy_mean_m;
        summary.completeness_before = before.completeness;
        summary.completeness_after = after.completeness;
        evaluation["mesh_before_first_true_pose"] = mesh_json(before);
        evaluation["mesh_after"] = mesh_json(after);
        evaluation["accuracy_after_over_before"] =
            before.accuracy_mean_m > 0 ? after.accuracy_mean_m / before.accuracy_mean_m : 0;
        if (config.evaluation.groundtruth_fusion) {
          std::vector<TriangleMesh> meshes;
          for (const RobotState& s : robots) meshes.push_back(s.truth_fused->mesh);
          const TriangleMesh truth_merged = merged_of(meshes, false);
          write_mesh(out / "merged_groundtruth_fusion.ply", truth_merged);
          const MeshFigures gt = reference.figures(truth_merged, threshold);
          summary.accuracy_groundtruth_fusion = gt.accuracy_mean_m;
          summary.completeness_groundtruth_fusion = gt.completeness;
          evaluation["mesh_groundtruth_fusion"] = mesh_json(gt);
          evaluation["completeness_after_over_groundtruth_fusion"] =
              gt.completeness > 0 ? after.completeness / gt.completeness : 0;
        }
        progress.advance();
        if (reintegrated_merged) {
          const MeshFigures re =
              reference.figures(transformed(*reintegrated_merged, anchor), threshold);
          summary.accuracy_reintegrated = re.accuracy_mean_m;
          summary.completeness_reintegrated = re.completeness;
          evaluation["mesh_reintegrated"] = mesh_json(re);
          if (summary.accuracy_groundtruth_fusion && *summary.accuracy_groundtruth_fusion > 0) {
            evaluation["accuracy_reintegrated_over_groundtruth_fusion"] =
                re.accuracy_mean_m / *summary.accuracy_groundtruth_fusion;
          }
        }
        progress.advance();
        progress.finish();
      });
    }
  }

  // ---- report.json
  json robots_json = json::array();
  for (const RobotState& s : robots) {
    const deform::DeformationStats& d = s.deformed.stats;
    json r = {{"id", s.recording->id},
              {"key_character", std::string(1, built.key_characters.at(s.recording->id))},
              {"depth_frames_with_odometry", s.frames_odometry.size()},
              {"frames_fused", s.fused.fused_stamps.size()},
              {"frames_skipped", s.fused.frames_skipped},
              {"submaps", s.fused.submaps.size()},
              {"keyframes", s.keyframe_stamps.size()},
              {"graph_nodes", built.nodes.at(s.recording->id).size()},
              {"tsdf_active_voxels", s.fused.active_voxels},
              {"tsdf_memory_bytes", s.fused.memory_bytes},
              {"mesh_odometry_triangles", s.fused.mesh.num_triangles()},
              {"mesh_corrected_triangles", s.deformed.mesh.num_triangles()},
              {"initialised_by_alignment", alignment.initialised.at(s.recording->id)},
              {"seconds",
               {{"integration", s.fused.integrate_seconds},
                {"meshing", s.fused.mesh_seconds},
                {"deformation", s.deformed.seconds}}},
              {"deformation",
               {{"nodes", d.num_nodes},
                {"edges", d.num_edges},
                {"keyframes", d.num_keyframes},
                {"observations", d.num_observations},
                {"fallback_observations", d.num_fallback_observations},
                {"iterations", d.iterations},
                {"initial_cost", d.initial_cost},
                {"final_cost", d.final_cost},
                {"converged", d.converged}}}};
    if (s.reintegrated)
      r["seconds"]["reintegration"] =
          s.reintegrated->integrate_seconds + s.reintegrated->mesh_seconds;
    robots_json.push_back(r);
  }
  json graph_json = {{"nodes", built.graph.vertices.size()},
                     {"odometry_edges", built.odometry_edges},
                     {"loop_closures_read", closures.size()},
                     {"loop_closures_used", built.closure_of_edge.size()},
                     {"loop_closures_skipped", built.closures_skipped},
                     {"inter_robot_closures", alignment.inter_robot_closures},
                     {"inter_robot_consistent_in_alignment", alignment.inter_robot_consistent},
                     {"inliers", pgo_result.inliers},
                     {"outliers", pgo_result.outliers},
                     {"gnc_iterations", pgo_result.gnc_iterations},
                     {"lm_iterations", pgo_result.iterations},
                     {"initial_cost", pgo_result.initial_cost},
                     {"final_cost", pgo_result.cost},
                     {"components", pgo_result.components},
                     {"converged", pgo_result.converged}};
  if (refinement) {
    graph_json["closure_refinement"] = {
        {"attempted", refinement->attempted},
        {"refined", refinement->refined},
        {"missing_frame", refinement->missing_frame},
        {"low_overlap", refinement->low_overlap},
        {"ill_conditioned", refinement->ill_conditioned},
        {"not_converged", refinement->not_converged},
        {"moved_too_far", refinement->moved_too_far},
        {"mean_translation_change_m", refinement->mean_translation_change},
        {"mean_rotation_change_deg", refinement->mean_rotation_change_deg},
        {"mean_change_chi2", refinement->mean_change_chi2},
        {"applied", refinement->applied}};
  }
  if (manifest.loop_closures) {
    const std::vector<int> truth =
        read_closure_truth_flags(*manifest.loop_closures, closures.size());
    if (!truth.empty()) {
      int tp = 0, fp = 0, fn = 0, tn = 0;
      for (std::size_t c = 0; c < built.edge_of_closure.size(); ++c) {
        const bool kept = pgo_result.inlier[built.edge_of_closure[c]];
        const bool real = truth[built.closure_of_edge[c]] == 1;
        (kept ? (real ? tp : fp) : (real ? fn : tn))++;
      }
      graph_json["closure_truth"] = {{"true_inliers_kept", tp},
                                     {"outliers_kept", fp},
                                     {"true_inliers_rejected", fn},
                                     {"outliers_rejected", tn},
                                     {"precision", tp + fp ? double(tp) / (tp + fp) : 1.0},
                                     {"recall", tp + fn ? double(tp) / (tp + fn) : 1.0}};
    }
  }
  json keys;
  for (const auto& [id, c] : built.key_characters) keys[id] = std::string(1, c);

  timer.add("total", seconds_since(run_start));
  summary.seconds = timer.seconds();
  json seconds(summary.seconds);
  const auto sec = [&](const char* k) {
    auto it = summary.seconds.find(k);
    return it == summary.seconds.end() ? 0.0 : it->second;
  };
  if (config.reintegrate && sec("reintegration") > 0) {
    evaluation["deformation_over_reintegration_seconds"] =
        sec("deformation") / sec("reintegration");
  }
  report = {{"dataset", manifest.manifest_path.string()},
            {"name", manifest.name},
            {"output", out.string()},
            {"robot_key_characters", keys},
            {"robots", robots_json},
            {"pose_graph", graph_json},
            {"seconds", seconds},
            {"render", render_report},
            {"evaluation", evaluation}};
  write_text_file_atomically(out / "report.json", report.dump(2) + "\n");

  std::ostringstream line;
  line.setf(std::ios::fixed);
  line.precision(2);
  line << "run: " << robots.size() << " robots, " << summary.loop_closures << " closures ("
       << summary.inliers << " kept, " << summary.outliers << " rejected)";
  if (summary.ate_after_rmse) {
    line.precision(3);
    line << ", ATE " << *summary.ate_before_rmse << " -> " << *summary.ate_after_rmse << " m";
  }
  if (summary.accuracy_after) {
    line.precision(1);
    line << ", accuracy " << *summary.accuracy_before * 1000 << " -> "
         << *summary.accuracy_after * 1000 << " mm";
    line.precision(3);
    line << ", completeness " << *summary.completeness_before << " -> "
         << *summary.completeness_after;
  }
  line.precision(1);
  line << " | s: fusion " << sec("fusion") << ", meshing " << sec("meshing") << ", pgo "
       << sec("pgo") << ", deformation " << sec("deformation");
  if (config.reintegrate) line << ", reintegration " << sec("reintegration");
  line << ", render " << sec("render") << ", evaluation "
       << sec("evaluation") + sec("groundtruth_fusion") << ", total " << sec("total");
  summary.line = line.str();
  return summary;
}

}  // namespace mm::pipeline
