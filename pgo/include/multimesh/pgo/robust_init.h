#pragma once
// Kimera-Multi's robust distributed initialisation (seed section 3.1 (1), equations 4-6): each pair
// of robots estimates its relative frame by robust pose averaging of the candidates its
// inter-robot loop closures give; a spanning tree rooted at the lowest robot id composes the pair
// transforms, and every robot's poses move into the root robot's frame. Robots that the tree does
// not reach form further groups, each with a tree of its own rooted at its lowest id.
#include <map>
#include <vector>

#include "multimesh/data/pose_graph.h"
#include "multimesh/pgo/gnc.h"

namespace mm::pgo {

struct RobustInitOptions {
  /// Semi-axes of the TLS acceptance region of a candidate frame transform around the average:
  /// rotation (dpgo uses about 30 degrees) and translation (a fraction of the scene's extent, the
  /// largest robot's trajectory diameter, so the test does not depend on units or frames).
  double max_rotation_deg = 30;
  double max_translation_fraction = 0.2;
  /// The scene's extent that fraction is of; 0: measured from the graph (largest_robot_extent).
  /// Given when the graph passed holds only part of the vertices (the distributed back end).
  double scene_extent = 0;
  /// A pair's transform is used only with at least this many inlier closures (dpgo: 2-5).
  int min_inliers = 3;
  GncSchedule gnc;
};

/// The frame of one robot pair (robot_a < robot_b): T_a_b maps robot b's frame into robot a's.
struct PairAlignment {
  char robot_a = 0;
  char robot_b = 0;
  int candidates = 0;   ///< distinct inter-robot closures between the two
  int inliers = 0;      ///< closures the robust average kept
  bool usable = false;  ///< inliers >= min_inliers
  Pose T_a_b = Pose::Identity();
};

struct RobustInitResult {
  char root = 0;  ///< the lowest robot id: its frame is the world
  /// Every robot placed by a spanning tree, in the frame of its tree's root (its group_root): the
  /// world for the root's group. A robot that met no other is absent (unaligned_robots).
  std::map<char, Pose> T_world_robot;
  std::map<char, char> group_root;          ///< per robot of T_world_robot: its tree's root
  std::vector<char> unaligned_robots;       ///< no usable pair with any robot: left in own frame
  std::vector<PairAlignment> pairs;         ///< every pair with inter-robot closures
  std::vector<std::pair<char, char>> tree;  ///< spanning-tree links (parent, child)
  /// Per edge of the input: 0 for an inter-robot closure the pair averaging rejected (or of an
  /// unusable pair), 1 otherwise. Usable as PgoOptions::initialization_weights.
  std::vector<double> edge_weights;
  PoseGraph
      graph;  ///< the input with every aligned robot's vertices moved into the root robot's frame
};

/// The largest robot's trajectory diameter: twice its vertices' largest distance from their
/// centroid (so that it does not depend on the robot's frame); 1 for an empty graph.
double largest_robot_extent(const PoseGraph& graph);

/// Robust initialisation of a multi-robot graph whose robots' vertices are each in their own frame.
/// A robot with no usable link is reported (warning and unaligned_robots) and left in its own
/// frame; robots linked among themselves but not to the root's group are placed in their own
/// group's frame (warning); the run goes on. Throws InputError on edges to unknown vertices.
RobustInitResult robust_initialize(const PoseGraph& graph, const RobustInitOptions& options = {});

}  // namespace mm::pgo
