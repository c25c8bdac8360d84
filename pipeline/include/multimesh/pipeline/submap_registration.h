#pragma once
// Overlapping sub-maps registered to each other: the back end's second source of constraints. A
// given loop closure ties one pair of frames; two sub-maps that overlap share whole surfaces, seen
// by several keyframes each. After the robust solve, every pair of sub-maps (of one robot or of
// two robots placed together) whose surfaces overlap at the solved poses is registered densely,
// and each registration that passes its gates becomes an edge of the pose graph weighed by the
// information of its own Hessian over its residual (as Voxgraph adds sub-map registrations to its
// pose graph, and Open3D's reconstruction system registers its fragments before the global
// optimisation). The robust solve then runs again over closures and registrations together, and
// the deformation bends each sub-map onto poses its neighbours agree with.
//
// What is registered is the keyframes' depth, frame to frame (registration/icp.h), not the
// sub-maps' meshes: a mesh is fused over a metre of drifting odometry, so it is no rigid body
// about any one of its keyframes (half a metre of path at 1 degree per metre of heading drift is
// 1.7 cm at 2 m), and a rigid mesh-to-mesh registration tied to one keyframe inherits that. On a
// 3-robot synthetic room its median error was 8.6 mm and 0.37 degrees against the true relative
// pose of the two keyframes; each depth frame is one instant and has none of it
// (docs/pipeline.md, "Sub-map registration").

#include <cstddef>
#include <string>
#include <vector>

#include "multimesh/data/dataset.h"
#include "multimesh/data/pose_graph.h"
#include "multimesh/pipeline/config.h"
#include "multimesh/pipeline/pose_graph_builder.h"
#include "multimesh/pipeline/robot_stages.h"

namespace mm::pipeline {

/// One registration between keyframes of two overlapping sub-maps: an edge from the target
/// keyframe's node to the source keyframe's, measurement T_target_source, information in the
/// edge's tangent.
struct SubmapConstraint {
  PoseGraphEdge edge;
  std::size_t target_robot = 0, target_submap = 0;  ///< robot index, sub-map index in its map
  std::size_t source_robot = 0, source_submap = 0;
  double view_overlap = 0;        ///< of the two views at the solved poses, the smaller share
  double overlap = 0;             ///< share of the source's samples paired at the end
  double rms = 0;                 ///< point-to-plane residual at the end, metres
  double conditioning = 0;        ///< IcpResult::conditioning
  double free_space_violation = 0;  ///< IcpResult::free_space_violation
  double translation_change = 0;  ///< from the solved relative pose, metres
  double rotation_change_deg = 0;
};

/// What one round of register_overlapping_submaps found.
struct SubmapRegistrationStats {
  std::size_t submaps = 0;          ///< with a surface and a keyframe
  std::size_t submap_pairs = 0;     ///< pairs of sub-maps with keyframe views that overlap
  std::size_t candidate_pairs = 0;  ///< keyframe pairs chosen in them: registered
  std::size_t registered = 0;       ///< passed every gate: edges of the graph
  std::size_t same_robot = 0;       ///< of those, between two sub-maps of one robot
  std::size_t low_overlap = 0;
  std::size_t ill_conditioned = 0;
  std::size_t not_converged = 0;
  std::size_t moved_too_far = 0;
  std::size_t contradicted = 0;  ///< the frames see through each other: a false overlap
  double mean_translation_change = 0;  ///< metres, over the registered pairs
  double mean_rotation_change_deg = 0;
  double median_rms = 0;  ///< metres, over the registered pairs
};

/// A robot's recording and its odometry-frame sub-maps, and the group of robots it was placed
/// with (robots of different groups are not in one frame and are never compared).
struct RobotFusedMap {
  const RobotRecording* recording = nullptr;
  const FusedMap* map = nullptr;
  int group = -1;  ///< -1: placed with no other robot, compared with itself only
};

/// Registers keyframes of overlapping sub-maps at the poses `solved` (the optimised graph's
/// vertices; `built` gives each robot's nodes and their odometry poses). Sub-maps are compared
/// when they are of one group, and, of one robot, not consecutive (odometry joins those). Each
/// keyframe is paired with the config.pairs_per_keyframe keyframes of other sub-maps whose views
/// overlap its own most. Registrations run in parallel; the result does not depend on the thread
/// count. Throws InputError for a keyframe's depth image that cannot be read.
std::vector<SubmapConstraint> register_overlapping_submaps(
    const std::vector<RobotFusedMap>& robots, const BuiltPoseGraph& built, const PoseGraph& solved,
    const SubmapRegistrationConfig& config, double voxel_size, SubmapRegistrationStats& stats);

}  // namespace mm::pipeline
