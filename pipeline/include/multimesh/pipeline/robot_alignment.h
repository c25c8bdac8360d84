#pragma once
// Robust initial placement of every robot's odometry frame in one world frame, from the
// inter-robot loop closures alone (the first step of the back end, seed section 3.1 (1),
// equations 4-6): the pgo stage's robust_initialize (GNC-TLS averaging of each pair's candidate
// transforms, spanning tree rooted at the lowest robot id), seen through the pipeline's robot ids.

#include <map>
#include <string>
#include <vector>

#include "multimesh/pgo/robust_init.h"
#include "multimesh/pipeline/pose_graph_builder.h"

namespace mm::pipeline {

struct RobotAlignment {
  /// T_world_odom per robot id, in the frame of its group's root robot (the world for the group of
  /// the lowest key character); a robot placed by no spanning tree is the identity.
  std::map<std::string, Pose> T_world_odom;
  std::map<std::string, bool> initialised;  ///< placed by a spanning tree (its root too)
  /// Per placed robot: the id of its spanning tree's root. Robots of different groups never met
  /// through a kept inter-robot closure, so their frames are unrelated.
  std::map<std::string, std::string> group_root;
  /// Per edge of the graph, for the chordal start: 1 for odometry and for the consistent
  /// inter-robot closures of the pairs used, 0 for every other closure (an intra-robot closure may
  /// be an outlier too, and the odometry chain is the safe start within a robot).
  std::vector<double> initialization_weights;
  std::size_t inter_robot_closures = 0;
  std::size_t inter_robot_consistent = 0;
  /// The graph with every placed robot's vertices in the world frame (X = T_world_odom X_odom).
  PoseGraph graph;
};

/// Deterministic. A robot with no usable link stays in its own frame (warning); the run goes on.
RobotAlignment align_robots(const BuiltPoseGraph& built,
                            const pgo::RobustInitOptions& options = {});

}  // namespace mm::pipeline
