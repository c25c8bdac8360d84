// report.json and the summary line (report.h). The field names are documented in docs/pipeline.md.

#include "multimesh/pipeline/report.h"

#include <nlohmann/json.hpp>
#include <sstream>

namespace mm::pipeline {
using json = nlohmann::json;

double ClosureTruthCounts::precision() const {
  return true_kept + outliers_kept ? double(true_kept) / (true_kept + outliers_kept) : 1.0;
}
double ClosureTruthCounts::recall() const {
  return true_kept + true_rejected ? double(true_kept) / (true_kept + true_rejected) : 1.0;
}

namespace {

/// Whether a kept loop-closure edge of the robot (a closure or a sub-map registration) joins a
/// node before `segment_start` to one at or after it.
bool joined_across(const BackEndResult& back_end, const std::string& id, double segment_start) {
  const std::vector<GraphNode>& nodes = back_end.built.nodes.at(id);
  const auto after = [&](Key key) {
    return nodes.at(key_index(key)).stamp >= segment_start - kSameStampTolerance;
  };
  const char c = back_end.built.key_characters.at(id);
  const PoseGraph& g = back_end.pgo.graph;
  for (std::size_t e = 0; e < g.edges.size(); ++e) {
    const PoseGraphEdge& edge = g.edges[e];
    if (edge.kind != EdgeKind::kLoopClosure || !back_end.pgo.inlier[e]) continue;
    if (key_robot(edge.from) != c || key_robot(edge.to) != c) continue;
    if (after(edge.from) != after(edge.to)) return true;
  }
  return false;
}

}  // namespace

RobotRecord robot_record(const RobotInput& robot, const RobotMap& map,
                         const RobotCorrection& correction, const BackEndResult& back_end) {
  const std::string& id = robot.recording.id;
  RobotRecord r;
  r.id = id;
  r.key_character = back_end.built.key_characters.at(id);
  r.depth_frames_with_odometry = robot.frames_odometry.size();
  r.odometry_source = robot.odometry_source;
  if (robot.tracking) {
    r.tracking_failures = robot.tracking->failures;
    r.odometry_segments = robot.tracking->segments.size();
    r.tracking_colour_use = robot.tracking->colour_use;
    r.tracking_colour_pull_median = robot.tracking->colour_pull_median;
    r.tracking_repeated_frames = robot.tracking->repeated_frames;
    // Each unbridged break is followed by the next segment's start, in order.
    std::size_t segment = 1;
    for (const TrackingBreak& b : robot.tracking->breaks) {
      RobotRecord::Break out{b, false};
      if (!b.bridged && segment < robot.tracking->segments.size()) {
        out.joined_by_loop_closure =
            joined_across(back_end, id, robot.tracking->segments[segment++].first_stamp);
      }
      r.tracking_breaks.push_back(out);
    }
  }
  r.frames = map.fused.frames;
  r.submaps = map.fused.submaps.size();
  r.keyframes = map.keyframe_stamps.size();
  r.graph_nodes = back_end.built.nodes.at(id).size();
  r.tsdf_active_voxels = map.fused.active_voxels;
  r.tsdf_memory_bytes = map.fused.memory_bytes;
  // From the sub-maps: the mesh itself is released once the maps made of it are done.
  r.mesh_odometry_triangles = triangle_count(map.fused);
  r.mesh_corrected_triangles = r.mesh_odometry_triangles;  // deformation keeps the triangles
  r.initialised_by_alignment = back_end.alignment.initialised.at(id);
  r.integration_seconds = map.fused.integrate_seconds;
  r.meshing_seconds = map.fused.mesh_seconds;
  r.deformation_seconds = correction.deformation.seconds;
  r.deformation = correction.deformation.stats;
  return r;
}

GraphRecord graph_record(const RunInputs& inputs, const BackEndResult& back_end) {
  GraphRecord g;
  const pgo::PgoResult& p = back_end.pgo;
  g.nodes = back_end.built.graph.vertices.size();
  g.odometry_edges = back_end.built.odometry_edges;
  g.closures_read = inputs.closures.size();
  g.closures_used = back_end.built.closure_of_edge.size();
  g.closures_skipped = back_end.built.closures_skipped;
  g.closures_source = inputs.closures_source;
  for (const NumberedClosure& c : inputs.closures) g.closures_detected += c.line == 0 ? 1 : 0;
  g.detection = inputs.detection;
  g.segment_breaks = back_end.built.segment_breaks;
  g.inter_robot_closures = back_end.alignment.inter_robot_closures;
  g.inter_robot_consistent = back_end.alignment.inter_robot_consistent;
  // Loop closures only: the sub-map registrations' edges are counted on their own.
  for (std::size_t e : back_end.built.edge_of_closure) (p.inlier[e] ? g.inliers : g.outliers)++;
  g.submap_rounds = back_end.submap_rounds;
  g.submap_edges_kept = back_end.submap_edges_kept;
  g.submap_edges_rejected = back_end.submap_edges_rejected;
  g.submap_translation_after = back_end.submap_translation_after;
  g.closure_noise = back_end.closure_noise;
  for (const OdometryNoiseScale& n : back_end.odometry_noise) {
    for (const auto& [id, character] : back_end.built.key_characters) {
      if (character == n.robot) g.odometry_noise.emplace_back(id, n);
    }
  }
  g.closure_translation_sigma = back_end.closure_translation_sigma;
  g.closure_rotation_sigma = back_end.closure_rotation_sigma;
  g.submap_rotation_after_deg = back_end.submap_rotation_after_deg;
  g.gnc_iterations = p.gnc_iterations;
  g.lm_iterations = p.iterations;
  g.initial_cost = p.initial_cost;
  g.final_cost = p.cost;
  g.components = p.components;
  g.converged = p.converged;
  g.refinement = back_end.refinement;
  if (!inputs.closure_truth.empty()) {
    ClosureTruthCounts t;
    for (std::size_t c = 0; c < back_end.built.edge_of_closure.size(); ++c) {
      const bool kept = p.inlier[back_end.built.edge_of_closure[c]];
      const bool real = inputs.closure_truth[back_end.built.closure_of_edge[c]];
      (kept ? (real ? t.true_kept : t.outliers_kept)
            : (real ? t.true_rejected : t.outliers_rejected))++;
    }
    g.truth = t;
  }
  return g;
}

namespace {

json breaks_json(const std::vector<RobotRecord::Break>& breaks) {
  json out = json::array();
  for (const RobotRecord::Break& b : breaks) {
    out.push_back({{"first_frame", b.tracking.first_frame},
                   {"first_stamp", b.tracking.first_stamp},
                   {"frames_missing", b.tracking.frames_missing},
                   {"bridged", b.tracking.bridged},
                   {"how", b.tracking.how},
                   {"joined_by_loop_closure", b.joined_by_loop_closure}});
  }
  return out;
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
          {"inlier_ratio_3cm", r.inlier_ratio_3cm},
          {"abs_depth_residual_histogram",
           {{"bin_width_m", r.histogram_bin_m}, {"counts", r.histogram}}}};
}
double ratio(double a, double b) { return b > 0 ? a / b : 0; }

json deformation_json(const deform::DeformationStats& d) {
  return {{"nodes", d.num_nodes},
          {"edges", d.num_edges},
          {"keyframes", d.num_keyframes},
          {"observations", d.num_observations},
          {"fallback_observations", d.num_fallback_observations},
          {"iterations", d.iterations},
          {"initial_cost", d.initial_cost},
          {"final_cost", d.final_cost},
          {"converged", d.converged}};
}

json robot_json(const RobotRecord& r) {
  json seconds = {{"integration", r.integration_seconds},
                  {"meshing", r.meshing_seconds},
                  {"deformation", r.deformation_seconds}};
  return {{"id", r.id},
          {"key_character", std::string(1, r.key_character)},
          {"depth_frames_with_odometry", r.depth_frames_with_odometry},
          {"odometry_source", r.odometry_source},
          {"tracking_failures", r.tracking_failures},
          {"odometry_segments", r.odometry_segments},
          {"tracking_colour_use", r.tracking_colour_use},
          {"tracking_colour_pull_median", r.tracking_colour_pull_median},
          {"tracking_repeated_frames", r.tracking_repeated_frames},
          {"tracking_breaks", breaks_json(r.tracking_breaks)},
          {"frames_fused", r.frames.fused},
          {"frames_skipped", r.frames.skipped()},
          {"frames_skipped_by_reason",
           {{"no_pose", r.frames.no_pose},
            {"unreadable", r.frames.unreadable},
            {"non_finite_pose", r.frames.non_finite_pose},
            {"no_depth_in_range", r.frames.no_depth_in_range}}},
          {"frames_without_color", r.frames.without_color},
          {"submaps", r.submaps},
          {"keyframes", r.keyframes},
          {"graph_nodes", r.graph_nodes},
          {"tsdf_active_voxels", r.tsdf_active_voxels},
          {"tsdf_memory_bytes", r.tsdf_memory_bytes},
          {"mesh_odometry_triangles", r.mesh_odometry_triangles},
          {"mesh_corrected_triangles", r.mesh_corrected_triangles},
          {"initialised_by_alignment", r.initialised_by_alignment},
          {"in_merged_map", !r.merged_map.empty()},
          {"merged_map", r.merged_map.empty() ? nlohmann::json() : nlohmann::json(r.merged_map)},
          {"seconds", seconds},
          {"deformation", deformation_json(r.deformation)}};
}

json refinement_json(const ClosureRefinementStats& r) {
  return {{"attempted", r.attempted},
          {"refined", r.refined},
          {"missing_frame", r.missing_frame},
          {"low_overlap", r.low_overlap},
          {"ill_conditioned", r.ill_conditioned},
          {"not_converged", r.not_converged},
          {"moved_too_far", r.moved_too_far},
          {"mean_translation_change_m", r.mean_translation_change},
          {"mean_rotation_change_deg", r.mean_rotation_change_deg},
          {"mean_change_chi2", r.mean_change_chi2},
          {"max_mean_change_chi2", r.max_mean_change_chi2},
          {"applied", r.applied}};
}

json submap_round_json(const SubmapRegistrationStats& r) {
  return {{"submaps", r.submaps},
          {"overlapping_submap_pairs", r.submap_pairs},
          {"keyframe_pairs", r.candidate_pairs},
          {"registered", r.registered},
          {"within_one_robot", r.same_robot},
          {"low_overlap", r.low_overlap},
          {"ill_conditioned", r.ill_conditioned},
          {"not_converged", r.not_converged},
          {"moved_too_far", r.moved_too_far},
          {"contradicted", r.contradicted},
          {"mean_translation_change_m", r.mean_translation_change},
          {"mean_rotation_change_deg", r.mean_rotation_change_deg},
          {"median_residual_m", r.median_rms}};
}

json graph_json(const GraphRecord& g) {
  json out = {{"nodes", g.nodes},
              {"odometry_edges", g.odometry_edges},
              {"loop_closures_read", g.closures_read},
              {"loop_closures_used", g.closures_used},
              {"loop_closures_skipped", g.closures_skipped},
              {"loop_closures_source", g.closures_source},
              {"loop_closures_detected", g.closures_detected},
              {"odometry_segment_breaks", g.segment_breaks},
              {"inter_robot_closures", g.inter_robot_closures},
              {"inter_robot_consistent_in_alignment", g.inter_robot_consistent},
              {"inliers", g.inliers},
              {"outliers", g.outliers},
              {"gnc_iterations", g.gnc_iterations},
              {"lm_iterations", g.lm_iterations},
              {"initial_cost", g.initial_cost},
              {"final_cost", g.final_cost},
              {"components", g.components},
              {"converged", g.converged}};
  if (g.refinement) out["closure_refinement"] = refinement_json(*g.refinement);
  if (!g.submap_rounds.empty()) {
    json rounds = json::array();
    for (const SubmapRegistrationStats& r : g.submap_rounds) rounds.push_back(submap_round_json(r));
    out["submap_registration"] = {{"rounds", rounds},
                                  {"edges_kept", g.submap_edges_kept},
                                  {"edges_rejected", g.submap_edges_rejected},
                                  {"mean_translation_after_m", g.submap_translation_after},
                                  {"mean_rotation_after_deg", g.submap_rotation_after_deg}};
  }
  if (const auto& n = g.closure_noise) {
    out["closure_noise"] = {{"closures", n->closures},
                            {"measured_translation_sigma_m", n->translation_sigma},
                            {"measured_rotation_sigma_rad", n->rotation_sigma},
                            {"given_translation_sigma_m", g.closure_translation_sigma},
                            {"given_rotation_sigma_rad", g.closure_rotation_sigma}};
  }
  if (!g.odometry_noise.empty()) {
    json robots = json::object();
    for (const auto& [id, n] : g.odometry_noise) {
      robots[id] = {{"keyframe_pairs", n.pairs},
                    {"confirmed_edges", n.confirmed.size()},
                    {"translation_over_assumed", n.translation},
                    {"rotation_over_assumed", n.rotation},
                    {"length_scale", n.length}};
    }
    out["odometry_noise"] = robots;
  }
  if (const auto& d = g.detection) {
    out["loop_detection"] = {{"keyframes", d->keyframes},
                             {"candidates", d->candidates},
                             {"relocalisation_candidates", d->relocalisation_candidates},
                             {"feature_verified", d->feature_verified},
                             {"verified", d->verified},
                             {"seconds_vocabulary", d->seconds_vocabulary},
                             {"seconds_retrieval", d->seconds_retrieval},
                             {"seconds_verification", d->seconds_verification}};
  }
  if (g.truth) {
    const ClosureTruthCounts& t = *g.truth;
    out["closure_truth"] = {{"true_inliers_kept", t.true_kept},
                            {"outliers_kept", t.outliers_kept},
                            {"true_inliers_rejected", t.true_rejected},
                            {"outliers_rejected", t.outliers_rejected},
                            {"precision", t.precision()},
                            {"recall", t.recall()}};
  }
  return out;
}

json render_json(const RenderResult& r) {
  json per_robot;
  for (const auto& [id, f] : r.consistency.before) {
    per_robot[id] = {{"before", residual_json(f)},
                     {"after", residual_json(r.consistency.after.at(id))}};
    const auto reintegrated = r.consistency.reintegrated.find(id);
    if (reintegrated != r.consistency.reintegrated.end()) {
      per_robot[id]["reintegrated"] = residual_json(reintegrated->second);
    }
  }
  json out = {{"consistency_before", residual_json(r.consistency.before_all)},
              {"consistency_after", residual_json(r.consistency.after_all)},
              {"consistency_per_robot", per_robot},
              {"consistency_images", r.consistency.images},
              {"overviews", r.overviews}};
  if (const auto& reintegrated = r.consistency.reintegrated_all) {
    out["consistency_reintegrated"] = residual_json(*reintegrated);
    out["consistency_after_minus_reintegrated_inlier_ratio"] =
        r.consistency.after_reintegrated_robots->inlier_ratio_3cm - reintegrated->inlier_ratio_3cm;
  }
  return out;
}

void add_trajectory_json(const TrajectoryEvaluation& t, json& e) {
  e["ate_before_rmse_m"] = t.ate_before_rmse;
  e["ate_after_rmse_m"] = t.ate_after.rmse;
  e["ate_after_over_before"] = ratio(t.ate_after.rmse, t.ate_before_rmse);
  e["ate_after"] = ate_json(t.ate_after);
  for (const auto& [id, a] : t.before_per_robot) {
    e["per_robot"][id]["ate_before_aligned_alone"] = ate_json(a);
    e["per_robot"][id]["ate_after_joint_alignment"] = ate_json(t.after_per_robot.at(id));
  }
}

void add_mesh_json(const MeshEvaluation& m, json& e) {
  e["mesh_before_first_true_pose"] = mesh_json(m.before);
  e["mesh_after"] = mesh_json(m.after);
  e["accuracy_after_over_before"] = ratio(m.after.accuracy_mean_m, m.before.accuracy_mean_m);
  if (m.truth_fusion) {
    e["mesh_groundtruth_fusion"] = mesh_json(*m.truth_fusion);
    e["completeness_after_over_groundtruth_fusion"] =
        ratio(m.after.completeness, m.truth_fusion->completeness);
  }
  if (m.reintegrated) {
    e["mesh_reintegrated"] = mesh_json(*m.reintegrated);
    if (m.truth_fusion && m.truth_fusion->accuracy_mean_m > 0) {
      e["accuracy_reintegrated_over_groundtruth_fusion"] =
          m.reintegrated->accuracy_mean_m / m.truth_fusion->accuracy_mean_m;
    }
  }
}

double seconds_of(const RunRecord& record, const std::string& stage) {
  const auto it = record.seconds.find(stage);
  return it == record.seconds.end() ? 0.0 : it->second;
}

/// The stage that took longest (not "total"); empty if none was timed.
std::string slowest_stage(const RunRecord& record) {
  std::string slowest;
  double most = -1;
  for (const auto& [stage, seconds] : record.seconds) {
    if (stage != "total" && seconds > most) {
      slowest = stage;
      most = seconds;
    }
  }
  return slowest;
}

}  // namespace

std::string report_json(const RunRecord& record) {
  json robots = json::array();
  json keys = json::object();
  for (const RobotRecord& r : record.robots) {
    robots.push_back(robot_json(r));
    keys[r.id] = std::string(1, r.key_character);
  }
  json evaluation = json::object();
  if (record.trajectories) add_trajectory_json(*record.trajectories, evaluation);
  if (record.meshes) add_mesh_json(*record.meshes, evaluation);
  if (record.reintegrated && seconds_of(record, "reintegration") > 0) {
    // Of the same robots (the first group): the merged map's cost beside what it replaces,
    // every depth frame fused again.
    const double reintegration = seconds_of(record, "reintegration");
    evaluation["deformation_over_reintegration_seconds"] =
        record.first_group_deformation_seconds / reintegration;
    evaluation["deformation_and_merge_over_reintegration_seconds"] =
        (record.first_group_deformation_seconds + record.first_group_merge_seconds) / reintegration;
  }
  json report = {{"dataset", record.dataset},
                 {"name", record.name},
                 {"output", record.output},
                 {"robot_key_characters", keys},
                 {"robots", robots},
                 {"pose_graph", graph_json(record.graph)},
                 {"seconds", record.seconds},
                 {"reused_stages", record.reused_stages},
                 {"render", record.render ? render_json(*record.render) : json::object()},
                 {"evaluation", evaluation}};
  if (record.ranks > 1) {
    // Only a run over several processes says so: the rest is the same as a run of one.
    report["ranks"] = {{"count", record.ranks},
                       {"traffic", json::parse(record.traffic_json)},
                       {"seconds_summed_over_ranks", true}};
  }
  return report.dump(2) + "\n";
}

std::string summary_line(const RunRecord& record) {
  const auto sec = [&](const char* stage) { return seconds_of(record, stage); };
  std::ostringstream line;
  line.setf(std::ios::fixed);
  line.precision(2);
  line << "run: " << record.robots.size() << " robots, " << record.graph.closures_used
       << " closures (" << record.graph.inliers << " kept, " << record.graph.outliers
       << " rejected)";
  if (record.graph.closures_detected > 0)
    line << " of " << record.graph.closures_detected << " detected";
  std::size_t tracked = 0;
  for (const RobotRecord& r : record.robots) tracked += r.odometry_source != "dataset";
  if (tracked > 0) line << ", odometry tracked for " << tracked << " robots";
  if (record.trajectories) {
    line.precision(3);
    line << ", ATE " << record.trajectories->ate_before_rmse << " -> "
         << record.trajectories->ate_after.rmse << " m";
  }
  if (record.meshes) {
    line.precision(1);
    line << ", accuracy " << record.meshes->before.accuracy_mean_m * 1000 << " -> "
         << record.meshes->after.accuracy_mean_m * 1000 << " mm";
    line.precision(3);
    line << ", completeness " << record.meshes->before.completeness << " -> "
         << record.meshes->after.completeness;
  }
  line.precision(1);
  line << " | s: ";
  if (sec("odometry") > 0) line << "odometry " << sec("odometry") << ", ";
  if (sec("loop_detection") > 0) line << "loop detection " << sec("loop_detection") << ", ";
  line << "fusion " << sec("fusion") << ", meshing " << sec("meshing") << ", pgo " << sec("pgo");
  if (sec("closure_refinement") > 0) line << ", closure refinement " << sec("closure_refinement");
  if (sec("submap_registration") > 0) {
    line << ", sub-map registration " << sec("submap_registration");
  }
  line << ", deformation " << sec("deformation") << ", merge " << sec("merge");
  if (record.reintegrated) line << ", reintegration " << sec("reintegration");
  if (sec("uncorrected_map") > 0) line << ", map before correction " << sec("uncorrected_map");
  line << ", write " << sec("write");
  if (record.render) line << ", render " << sec("render");
  line << ", evaluation " << sec("evaluation") + sec("groundtruth_fusion") << ", total "
       << sec("total");
  if (const std::string slowest = slowest_stage(record); !slowest.empty()) {
    line << "; slowest: " << slowest << " (" << sec(slowest.c_str()) << " s)";
  }
  if (!record.reused_stages.empty()) {
    line << "; reused " << record.reused_stages.size() << " stored stages";
  }
  return line.str();
}

}  // namespace mm::pipeline
