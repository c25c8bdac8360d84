#pragma once
// Robust initial placement of every robot's odometry frame in one world frame, from the
// inter-robot loop closures alone (the first step of the back end, seed section 3.1 (1)).
//
// An adapter until the pgo stage exports its own robust initialisation: each inter-robot closure
// between node i of robot a and node j of robot b gives a candidate T_oa_ob = X_ai Z X_bj^-1
// (dpgo's candidate); per robot pair the largest set of mutually consistent candidates (rotations
// within `max_rotation_deg`, translations within `max_translation_m` of one another's) is kept, its
// rotations averaged (chordal mean) and translations averaged; then a spanning tree from the first
// robot, strongest pairs first, places the others (Kimera-Multi's leader is the lowest id).

#include <map>
#include <string>
#include <vector>

#include "multimesh/pipeline/pose_graph_builder.h"

namespace mm::pipeline {

struct AlignmentOptions {
  double max_rotation_deg = 30.0;  ///< dpgo's GNC-TLS rotation threshold
  double max_translation_m = 1.0;  ///< candidates differ by the drift between their frames
  int min_inliers = 2;
};

struct RobotAlignment {
  /// T_world_odom per robot id; the first robot (and any robot not reached) is the identity.
  std::map<std::string, Pose> T_world_odom;
  std::map<std::string, bool> initialised;  ///< reached by the spanning tree (the first robot too)
  /// Per edge of the graph, for the chordal start: 1 for odometry and for the consistent
  /// inter-robot closures of the pairs used, 0 for every other closure (an intra-robot closure may
  /// be an outlier too, and the odometry chain is the safe start within a robot).
  std::vector<double> initialization_weights;
  std::size_t inter_robot_closures = 0;
  std::size_t inter_robot_consistent = 0;
};

/// `robot_order`: robot ids, the first one the root. Deterministic.
RobotAlignment align_robots(const BuiltPoseGraph& built,
                            const std::vector<std::string>& robot_order,
                            const AlignmentOptions& options = {});

/// The graph's vertices moved into the world frame (X = T_world_odom(robot) X_odom).
PoseGraph place_in_world(const BuiltPoseGraph& built, const RobotAlignment& alignment);

}  // namespace mm::pipeline
