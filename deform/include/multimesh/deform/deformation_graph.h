#pragma once
// Deformation graph of one robot (seed section 3.1 (3), equations 11-13): moves the robot's mesh,
// fused in its drifting odometry frame, onto its optimised trajectory without re-fusing.
//
// Use:
//   auto graph = DeformationGraph::build(mesh_odom, keyframes, camera, options);
//   graph.optimize();                                   // eq. 11, on Ceres
//   TriangleMesh mesh_world = graph.deform(mesh_odom);  // eq. 12-13
//
// One robot in, one robot out: nothing here reads another robot's data. Results are the same
// whatever the thread count (the optimisation runs single-threaded; interpolation is per vertex).

#include <Eigen/Geometry>
#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

#include "multimesh/data/camera.h"
#include "multimesh/data/mesh.h"
#include "multimesh/data/pose.h"
#include "multimesh/deform/keyframes.h"

namespace mm::deform {

struct DeformationOptions {
  /// Edge of the vertex-clustering grid that makes control nodes (metres). 0.5 m suits rooms: a
  /// room sweep of a few metres then has hundreds to a few thousand nodes, fine enough to follow
  /// drift that changes over a metre of path, while each cell still holds hundreds of vertices of
  /// a 1-2 cm mesh (Kimera-PGMO's 1.5-3 m is for campus-scale maps, too coarse for a room).
  double node_grid = 0.5;
  /// Nodes per vertex in the interpolation (eq. 12-13); dmax is the distance to the (k+1)-th.
  int k = 4;
  /// Give each control node a rotation R_k as well as a translation t_k (6 instead of 3 unknowns
  /// per node). On by default: on the bent-wall test (10 m, 3 degrees of yaw drift) it ends at
  /// 1.2 mm mean / 6.5 mm max error against 3.3 mm / 42 mm with translations only (Kimera-Multi's
  /// choice), for about 0.2 s more optimisation on a 1M-vertex room (docs/deformation.md). Without
  /// rotations a turning correction is followed only to first order (angle x node spacing).
  bool node_rotations = true;
  /// Information weights (1 / variance) of the three terms of eq. 11. The anchor is strong so that
  /// keyframes end on the optimised trajectory; rigidity and observation are balanced as in
  /// Kimera-PGMO (same variance for both). Translation residuals are in metres, rotation residuals
  /// of the anchor in radians.
  double anchor_weight = 1e4;
  double rigidity_weight = 1.0;
  double observation_weight = 1.0;
  /// A keyframe observes the control nodes inside its camera frustum, between these depths
  /// (metres), and not hidden behind the simplified mesh (a coarse z-buffer, one cell per
  /// `visibility_downsample` x `visibility_downsample` pixels).
  double min_depth = 0.1;
  double max_depth = 5.0;
  int visibility_downsample = 8;
  /// Levenberg-Marquardt iterations at most.
  int max_iterations = 100;
  /// Threads for visibility and interpolation; 0 = all cores. Does not change results.
  int num_threads = 0;
};

/// One keyframe: its pose in the robot's odometry frame (the one the mesh was fused with) and its
/// optimised pose in the world frame (the back end's result).
struct Keyframe {
  double timestamp = 0;
  Pose T_odom_camera = Pose::Identity();
  Pose T_world_camera_optimised = Pose::Identity();
};

struct DeformationStats {
  std::size_t num_nodes = 0;
  std::size_t num_edges = 0;  ///< undirected node-node edges
  std::size_t num_keyframes = 0;
  std::size_t num_observations = 0;  ///< keyframe-node links, fallback links included
  /// Links added for nodes in a connected piece of the graph that no keyframe observes: each such
  /// node is tied to the keyframe whose camera (odometry pose) is nearest, so the problem stays
  /// well posed.
  std::size_t num_fallback_observations = 0;
  int iterations = 0;
  double initial_cost = 0;  ///< Ceres' cost (half the sum of squared weighted residuals)
  double final_cost = 0;
  bool converged = false;
  double build_seconds = 0;
  double optimize_seconds = 0;
};

/// A control node's influence on one vertex (eq. 13).
struct NodeWeight {
  std::uint32_t node = 0;
  double weight = 0;
};

class DeformationGraph {
 public:
  /// Control nodes by vertex clustering of `mesh_in_odom_frame` on a grid of options.node_grid
  /// (each node at the mean of its cell's vertices), node-node edges along the clustered mesh's
  /// triangle edges, one keyframe node per keyframe linked to the control nodes it observes.
  /// Throws InputError on non-finite vertices or poses (naming the vertex or keyframe), an invalid
  /// camera, bad options, or a non-empty mesh with no keyframe.
  static DeformationGraph build(const TriangleMesh& mesh_in_odom_frame,
                                const std::vector<Keyframe>& keyframes, const PinholeCamera& camera,
                                const DeformationOptions& options = {});

  /// Solves eq. 11 with Levenberg-Marquardt on Ceres: keyframe poses anchored to their optimised
  /// poses, rigidity between neighbouring nodes, observation consistency between keyframes and the
  /// nodes they observe. Before the call, every node is at its original place (identity).
  void optimize();

  /// Eq. 12-13: every vertex moves by its k nearest control nodes; triangles, colours and robot ids
  /// are kept, normals turn with the blended node rotation. `mesh_in_odom_frame` need not be the
  /// mesh the graph was built from (any mesh in the same odometry frame).
  TriangleMesh deform(const TriangleMesh& mesh_in_odom_frame) const;

  /// deform() on vertices [first, end) of `mesh` only, in place (their normals too), for a graph
  /// built from that part of a larger mesh (one sub-map of a robot's mesh) without copying the
  /// rest. Throws InputError on a bad range or a non-finite vertex in it.
  void deform_in_place(TriangleMesh& mesh, std::size_t first, std::size_t end) const;

  /// The nodes that move vertex `v` (odometry frame) and their weights (eq. 13), nearest first;
  /// the weights sum to one. Empty if the graph has no nodes. Builds a k-d tree per call: for
  /// inspection and tests, not for loops over vertices (deform() does those).
  std::vector<NodeWeight> interpolation_weights(const Eigen::Vector3d& v) const;

  std::size_t num_nodes() const { return node_positions_.size(); }
  /// g_k: original node positions (odometry frame).
  const std::vector<Eigen::Vector3d>& node_positions() const { return node_positions_; }
  /// t_k: node positions after the optimisation (world frame); equal to g_k before it.
  const std::vector<Eigen::Vector3d>& node_translations() const { return node_translations_; }
  /// R_k (identity unless options.node_rotations).
  const std::vector<Eigen::Quaterniond>& node_rotations() const { return node_rotations_; }
  /// Undirected node-node edges (a < b), sorted.
  const std::vector<std::pair<std::uint32_t, std::uint32_t>>& edges() const { return edges_; }
  /// Per keyframe, the control nodes it is linked to (observed or fallback), sorted.
  const std::vector<std::vector<std::uint32_t>>& observed_nodes() const { return observed_; }
  /// X_i after the optimisation (T_world_camera); the optimised input poses before it.
  const std::vector<Pose>& keyframe_poses() const { return keyframe_poses_; }
  const DeformationStats& stats() const { return stats_; }
  const DeformationOptions& options() const { return options_; }

 private:
  DeformationOptions options_;
  std::vector<Keyframe> keyframes_;
  std::vector<Eigen::Vector3d> node_positions_;
  std::vector<Eigen::Vector3d> node_translations_;
  std::vector<Eigen::Quaterniond> node_rotations_;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> edges_;
  std::vector<std::vector<std::uint32_t>> observed_;
  std::vector<Pose> keyframe_poses_;
  DeformationStats stats_;
};

/// build() + optimize() + deform() in one call: `mesh_in_odom_frame` moved onto the optimised
/// keyframe poses. Fills `stats` if given.
TriangleMesh correct_mesh(const TriangleMesh& mesh_in_odom_frame,
                          const std::vector<Keyframe>& keyframes, const PinholeCamera& camera,
                          const DeformationOptions& options = {},
                          DeformationStats* stats = nullptr);

/// Eq. 13 on sorted distances: `sorted_distances` holds the distances from a vertex to its nearest
/// nodes, ascending, `count` of them (at most k + 1 are read). Writes the weights of the nodes used
/// into `weights` and returns how many are used:
///  - count >= k + 1: the k nearest, s_j = (1 - d_j / dmax)^2 normalised, dmax = d_{k+1};
///  - 1 <= count <= k (the graph has fewer than k + 1 nodes): all `count` nodes, with dmax twice
///    the farthest one's distance, so that every available node keeps a share;
///  - if every weight is zero (all used nodes as far as dmax, or dmax = 0), equal weights: the
///    limit of eq. 13 as the nodes tie. Never NaN; the weights always sum to one.
int interpolation_weights(const double* sorted_distances, int count, int k, double* weights);

}  // namespace mm::deform
