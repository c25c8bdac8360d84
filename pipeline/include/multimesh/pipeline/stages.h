#pragma once
// The stages of `multimesh run`, each a function over explicit inputs and outputs, in the order
// run_pipeline (pipeline.h) calls them:
//
//   load_run_inputs        the manifest, each robot's trajectories, the loop closures
//   track_robot, detect_closures   the front end where the dataset has no odometry or closures:
//                          RGB-D odometry per robot, loop-closure detection across robots
//   map_robot              per robot, its data alone: fusion + meshing in its odometry frame,
//                          keyframes
//   run_back_end           the robots meet: pose graph, robust placement (eq. 4-6), GNC-TLS
//                          optimisation, closure refinement
//   correct_robot          per robot again: every frame's optimised pose, the deformation of
//                          its sub-maps (eq. 11-13)
//   map_groups, merge_corrected_maps   the corrected sub-maps of each group of robots that
//                          met fused into one map (and of each robot that met none, alone)
//   uncorrected_map        per robot, its sub-maps fused as they lie: the map before correction
//   fuse_recordings        optional references: a group's recordings fused together at optimised
//                          or true poses
//   render_run             consistency images and overviews
//   evaluate_trajectories, evaluate_meshes   figures against ground truth, where there is some
//
// Writing the outputs and the report are in outputs.h and report.h.

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "multimesh/data/closure_evidence.h"
#include "multimesh/data/dataset.h"
#include "multimesh/data/exchange.h"
#include "multimesh/data/mesh.h"
#include "multimesh/data/odometry_stats.h"
#include "multimesh/data/trajectory.h"
#include "multimesh/loops/detect.h"
#include "multimesh/loops/keyframes.h"
#include "multimesh/pgo/optimize.h"
#include "multimesh/pipeline/closure_noise.h"
#include "multimesh/pipeline/closure_refinement.h"
#include "multimesh/pipeline/config.h"
#include "multimesh/pipeline/evaluation.h"
#include "multimesh/pipeline/odometry_noise.h"
#include "multimesh/pipeline/pose_graph_builder.h"
#include "multimesh/pipeline/robot_alignment.h"
#include "multimesh/pipeline/robot_stages.h"
#include "multimesh/pipeline/submap_registration.h"

namespace mm::pipeline {

/// Wall time per stage ("fusion", "pgo", ...), summed over calls.
class StageTimes {
 public:
  void add(const std::string& stage, double seconds) { seconds_[stage] += seconds; }
  /// Seconds of `stage` so far; 0 if it never ran.
  double operator[](const std::string& stage) const;
  const std::map<std::string, double>& all() const { return seconds_; }

 private:
  std::map<std::string, double> seconds_;
};

// ---- load

struct RobotInput {
  RobotRecording recording;
  /// T_odom_camera: the dataset's as read, or the front end's; empty until one is there.
  Trajectory odometry;
  /// The dataset's odometry, to be refined by the images (frontend.odometry refine or auto).
  std::optional<Trajectory> prior_odometry;
  std::optional<Trajectory> truth;  ///< T_world_camera, as read: for evaluation only
  Trajectory frames_odometry;       ///< the odometry at every depth stamp that has a pose
  /// "dataset", "rgbd" or "refined" (the dataset's refined by the images): where `odometry` came
  /// from.
  std::string odometry_source;
  /// Depth stamps where the odometry starts again after a tracking failure: no odometry edge
  /// crosses them (empty for the dataset's odometry).
  std::vector<double> segment_starts;
  std::optional<RobotOdometryStats> tracking;  ///< the front end's, if it tracked the robot
};

struct RunInputs {
  DatasetManifest manifest;
  std::vector<RobotInput> robots;
  /// The dataset's closures (with their file lines), then the detected ones (line 0, each with
  /// the information its registration measured).
  std::vector<NumberedClosure> closures;
  std::string closures_source;                     ///< "dataset", "detect", "both" or "none"
  std::optional<loops::LoopStats> detection;       ///< if closures were detected
  std::vector<ClosureEvidence> detected_closures;  ///< what the detector measured of each
  /// Per closure, whether it is a true one, from loop_closures_truth.txt beside the closures
  /// (synthetic datasets); empty when there is no such file.
  std::vector<bool> closure_truth;
  bool all_robots_have_truth() const;
};

/// Reads the manifest, each robot's trajectories and the loop closures (of config.frontend: the
/// dataset's are not read where it says not to use them). A robot's odometry stays empty where
/// the front end is to track it. Ground truth is read for evaluation only. Throws InputError for
/// a dataset without robots, a robot without odometry under `frontend.odometry: dataset`, or one
/// whose depth frames have no odometry pose. In a run over several processes, this one rank
/// `rank` of `ranks`, a robot outside its share (share_of_rank, in manifest order) gets its
/// recording alone: its files are for the process that owns it to read.
RunInputs load_run_inputs(const std::filesystem::path& dataset, const FrontEndConfig& frontend = {},
                          int rank = 0, int ranks = 1);

// ---- front end: where the dataset has no odometry or no closures

/// Whether the front end must track `robot` (its odometry is empty).
bool needs_tracking(const RobotInput& robot);
/// RGB-D odometry of one robot from its own images (odometry::track_sequence), with its
/// prior_odometry as the prior where it has one.
odometry::OdometryResult track_robot(const RobotInput& robot, const FrontEndConfig& frontend);
/// Makes `tracked` the robot's odometry: fills odometry, frames_odometry, segment_starts and
/// tracking. Throws InputError naming the robot if no frame could be tracked.
void use_tracked_odometry(RobotInput& robot, odometry::OdometryResult tracked);
/// Whether config asks for closures detected from the images (given what the dataset has).
bool needs_detection(const RunInputs& inputs, const FrontEndConfig& frontend);
/// The robot's keyframes for loop detection (loops::extract_keyframes); its odometry spaces them.
loops::RobotKeyframes robot_keyframes(const RobotInput& robot, const FrontEndConfig& frontend);
/// The loop closures detected across the robots' keyframes (loops::detect_loop_closures of each
/// robot's robot_keyframes) appended to inputs.closures with their measured information.
void add_detected_closures(RunInputs& inputs, const loops::LoopDetection& detection);

// ---- per robot: its own data only

struct RobotMap {
  FusedMap fused;  ///< in the odometry frame, sub-maps of config.fusion.submap_length
  std::vector<double> keyframe_stamps;
};
/// Fusion + meshing in the robot's odometry frame (fuse_robot), then its keyframes.
RobotMap map_robot(const RobotInput& robot, const PipelineConfig& config);
/// The fusion alone, and the map made of it (keyframes chosen on the odometry): map_robot in two
/// steps, for a fusion stored by an earlier run (`run --resume`). With a `submap_folder`, the
/// sub-maps' meshes are streamed through it, and with a `rider` its frames are fused there too
/// (fuse_robot).
FusedMap fuse_odometry_map(const RobotInput& robot, const PipelineConfig& config,
                           const std::filesystem::path& submap_folder = {},
                           RidingFusion* rider = nullptr);
RobotMap robot_map(const RobotInput& robot, FusedMap fused, const PipelineConfig& config);

// ---- back end: the robots meet

struct BackEndResult {
  BuiltPoseGraph built;
  RobotAlignment alignment;
  pgo::PgoResult pgo;
  std::optional<ClosureRefinementStats> refinement;  ///< if refinement ran
  /// What each round of sub-map registration found (none if it did not run), and of its last
  /// round's registrations, the ones the robust solve kept.
  std::vector<SubmapRegistrationStats> submap_rounds;
  std::size_t submap_edges_kept = 0, submap_edges_rejected = 0;
  /// Mean disagreement of the kept registrations with the final solve (metres, degrees).
  double submap_translation_after = 0, submap_rotation_after_deg = 0;
  /// The sub-map registrations of the last round: pgo.graph's edges from `first_submap_edge` on.
  std::vector<SubmapConstraint> submap_constraints;
  std::size_t first_submap_edge = 0;
  /// The noise of the closures that came without one (the dataset's), measured from their
  /// residuals at the last solve, and the sigmas they were given: the larger of that and the
  /// assumed PoseGraphNoise loop sigmas (an estimate at the optimum is a lower bound).
  /// Each robot's odometry noise over the assumed one, measured against the last round's
  /// registrations of its consecutive keyframes (odometry_noise.h); empty without them.
  std::vector<OdometryNoiseScale> odometry_noise;
  std::optional<ClosureNoiseEstimate> closure_noise;
  double closure_translation_sigma = 0, closure_rotation_sigma = 0;
  /// The input closures the optimisation kept, in input order.
  std::vector<LoopClosure> inlier_closures(const std::vector<NumberedClosure>& closures) const;
};

/// Pose graph of every robot's keyframes and closure frames, robust placement of the robots,
/// GNC-TLS optimisation, then (config.closure_refinement) the kept closures re-measured by ICP and
/// the graph solved again, then (config.submap_registration) the overlapping sub-maps of robots
/// placed together registered to each other and the graph solved again, robustly, with them.
/// `times` gets pose_graph, robust_init, pgo, closure_refinement and submap_registration.
BackEndResult run_back_end(const RunInputs& inputs, const std::vector<RobotMap>& maps,
                           const PipelineConfig& config, StageTimes& times);

/// The robots the back end placed together, one group per spanning tree of the robust placement
/// (indices into inputs.robots, in input order): first the group of the world's root robot (the
/// lowest key character), then the others by their root. Each group gets one merged map, in its
/// root's frame. A robot placed by no tree met no other robot through a kept inter-robot closure:
/// it is warned about by name and is in no group; its map stays in its own frame, never merged
/// at a guessed place.
std::vector<std::vector<std::size_t>> map_groups(const RunInputs& inputs,
                                                 const BackEndResult& back_end);
/// The merged map's file name (no extension) of groups[g]: "merged" for the first group,
/// "merged_<root id>" for the others.
std::string merged_map_name(const RunInputs& inputs,
                            const std::vector<std::vector<std::size_t>>& groups, std::size_t g);

// ---- per robot again: onto the optimised trajectory

struct RobotCorrection {
  Pose T_world_odom = Pose::Identity();  ///< the robust placement: the "before" world frame
  Trajectory frames_corrected;           ///< optimised, world frame, at frames_odometry's stamps
  SubmapDeformation deformation;         ///< the odometry-frame sub-maps moved onto them
};
RobotCorrection correct_robot(const RobotInput& robot, const RobotMap& map,
                              const BackEndResult& back_end, const PipelineConfig& config);

// ---- evaluation

/// Per closure of inputs.closures, whether it lies within 5 cm and 3 degrees of the relative pose
/// of the robots' ground truths at its two stamps (for closures without loop_closures_truth.txt:
/// detected ones, or a real dataset's). Needs every robot's ground truth.
std::vector<bool> judge_closures_by_truth(const RunInputs& inputs);

// ---- maps

/// The meshes as one (deform::merge_robot_meshes): per-vertex robot ids, colours kept or by robot.
TriangleMesh merge_meshes(const std::vector<TriangleMesh>& meshes, bool color_by_robot = false);
/// The same, freeing each input as it is merged (for meshes that are not needed afterwards).
TriangleMesh merge_meshes(std::vector<TriangleMesh>&& meshes, bool color_by_robot = false);
/// The corrected sub-maps of the robots `robots` (indices into inputs.robots) as ONE mesh: each
/// robot's deformed sub-maps rendered alone (depth and colour, render::RayCaster) from one in
/// config.merge.view_every of their frames' optimised poses, those virtual views fused into one
/// TSDF at config.merge.voxel_size and meshed once. Overlapping copies of a surface, a few
/// centimetres apart after correction, become one sheet at their weighted mean. robot_ids[v] is
/// the robot with the most corrected vertices near v.
TriangleMesh merge_corrected_maps(const RunInputs& inputs, const std::vector<RobotMap>& maps,
                                  const std::vector<RobotCorrection>& corrections,
                                  const std::vector<std::size_t>& robots,
                                  const PipelineConfig& config);
/// One merged map per group of map_groups, each in its group root's frame, and the corrected map
/// of each robot in no group, in its own frame.
struct MergedMaps {
  std::vector<std::vector<std::size_t>> groups;  ///< map_groups: indices into inputs.robots
  std::vector<TriangleMesh> meshes;              ///< merge_corrected_maps of each group
  std::vector<double> seconds;                   ///< the merge of each group
  std::map<std::size_t, TriangleMesh> lone;      ///< merge_corrected_maps of {r}, r in no group
  /// The group robot `r` is in; none for a robot that met no other.
  std::optional<std::size_t> group_of(std::size_t r) const;
};
/// The robot's sub-maps as they lie in its odometry frame, seen from its odometry poses and fused
/// into one surface the way merge_corrected_maps fuses the corrected ones: its map before
/// correction, at merge.before_voxel_size (twice the merged map's voxel at the defaults). A
/// concatenation of the sub-maps would hold one copy of a surface per visit; this holds one per
/// place that drift moved apart by more than its truncation.
TriangleMesh uncorrected_map(const RobotInput& robot, const RobotMap& map,
                             const PipelineConfig& config);
/// Each robot's uncorrected map (odometry frame) at its robust placement: the map before
/// correction in the world frame.
std::vector<TriangleMesh> meshes_before_correction(std::vector<TriangleMesh> uncorrected,
                                                   const std::vector<RobotCorrection>& corrections);

// ---- renders

struct ResidualFigures {
  std::size_t pixels = 0;
  double median_abs_residual_m = 0;
  double inlier_ratio_3cm = 0;
  /// |residual| counts in bins of histogram_bin_m from 0, the last one everything beyond.
  double histogram_bin_m = 0;
  std::vector<std::uint64_t> histogram;
};
struct ConsistencyFigures {
  std::map<std::string, ResidualFigures> before, after;  ///< per robot id
  ResidualFigures before_all, after_all;
  /// The reintegrated map (--reintegrate) from the optimised poses of the first group's robots,
  /// and the merged map's figures over the same robots (after_all may hold other groups too).
  std::map<std::string, ResidualFigures> reintegrated;
  std::optional<ResidualFigures> reintegrated_all, after_reintegrated_robots;
  std::vector<std::string> images;  ///< relative to the output folder
};
struct RenderResult {
  ConsistencyFigures consistency;
  std::vector<std::string> overviews;  ///< relative to the output folder
};
/// Consistency images of the map before and after correction from each robot's poses, and
/// overview pictures of the first merged map coloured by robot, into out/consistency/ and
/// out/overviews/. The map before correction is made of the robots' uncorrected maps
/// (uncorrected_map, odometry frame). The robots of a merged map see that map; a robot in none
/// sees its own corrected map. With `reintegrated` (the first group re-fused at its optimised
/// poses), that group's robots see it too, from the same poses as the merged map.
RenderResult render_run(const RunInputs& inputs, std::vector<TriangleMesh> uncorrected,
                        const std::vector<RobotCorrection>& corrections, const MergedMaps& merged,
                        const TriangleMesh* reintegrated, const RenderConfig& config,
                        const std::filesystem::path& out);

// ---- evaluation

struct TrajectoryEvaluation {
  double ate_before_rmse = 0;  ///< odometry, each robot aligned alone, pooled over robots
  AteFigures ate_after;        ///< optimised, one rigid alignment for all robots
  Pose joint_alignment = Pose::Identity();  ///< T_truth_world of that alignment
  std::map<std::string, AteFigures> before_per_robot, after_per_robot;
};
/// Needs every robot's ground truth. The robots of one group (map_groups) share one alignment to
/// the truth: the first group's is joint_alignment, its ATE ate_after; a robot in no group is
/// aligned alone.
TrajectoryEvaluation evaluate_trajectories(const RunInputs& inputs,
                                           const std::vector<RobotCorrection>& corrections,
                                           const std::vector<std::vector<std::size_t>>& groups);

/// The maps to compare with the ground-truth mesh; null = not made.
struct MapsToEvaluate {
  std::vector<const TriangleMesh*> odometry_meshes;  ///< per robot, uncorrected_map
  const TriangleMesh* merged = nullptr;              ///< after correction, world frame
  const TriangleMesh* truth_fusion = nullptr;        ///< fused at true poses
  const TriangleMesh* reintegrated = nullptr;        ///< fused at optimised poses, world frame
};
struct MeshEvaluation {
  MeshFigures before;  ///< each odometry map placed by its robot's first true pose
  MeshFigures after;
  std::optional<MeshFigures> truth_fusion, reintegrated;
};
/// `joint_alignment` puts the world frame on the truth (the optimisation's gauge is arbitrary).
MeshEvaluation evaluate_meshes(const RunInputs& inputs, const TriangleMesh& reference,
                               const MapsToEvaluate& maps, const Pose& joint_alignment,
                               const EvaluationConfig& config);

}  // namespace mm::pipeline
