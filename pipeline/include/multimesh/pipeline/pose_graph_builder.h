#pragma once
// The multi-robot pose graph of a run: one node per keyframe and per frame a loop closure names,
// odometry edges between consecutive nodes of a robot, loop-closure edges as measured.

#include <cstddef>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "multimesh/data/dataset.h"
#include "multimesh/data/pose_graph.h"
#include "multimesh/data/trajectory.h"
#include "multimesh/pipeline/config.h"

namespace mm::pipeline {

/// What the graph builder needs of one robot: its odometry (T_odom_camera, any stamps), the
/// depth stamps chosen as keyframes, and the stamps where its odometry starts a new segment
/// after a tracking failure (no odometry edge crosses one).
struct RobotOdometry {
  std::string id;
  Trajectory odometry;
  std::vector<double> keyframe_stamps;
  std::vector<double> segment_starts;
};

/// The GTSAM symbol character of each robot id, deterministic from the ids in manifest order: if
/// every id is one distinct letter or digit, that character (so "a" stays 'a', as in the shared
/// multi-robot sets); otherwise 'a', 'b', ... by position (then 'A'..'Z'). Throws InputError for
/// more than 52 robots with such ids.
std::map<std::string, char> robot_key_characters(const std::vector<std::string>& robot_ids);

/// A loop closure with the line of loop_closures.txt it came from (for messages; 0 for a
/// detected closure) and, for a detected one, the information its registration measured (else
/// PoseGraphNoise's loop-closure noise stands for it).
struct NumberedClosure {
  LoopClosure closure;
  std::size_t line = 0;
  std::optional<Eigen::Matrix<double, 6, 6>> information;
};

/// Reads loop_closures.txt through the data layer, each closure with the line the reader found it
/// on.
std::vector<NumberedClosure> read_numbered_closures(const std::filesystem::path& file);

/// One node of a robot: a depth stamp and its odometry pose there.
struct GraphNode {
  double stamp = 0;
  Pose T_odom_camera = Pose::Identity();
  Key key = 0;
  bool keyframe = false;  ///< false: a frame added only because a closure names it
};

struct BuiltPoseGraph {
  PoseGraph graph;  ///< vertices hold the odometry poses (each robot in its own frame)
  std::map<std::string, char> key_characters;
  /// Per robot id, its nodes in time order; node i has key make_key(character, i).
  std::map<std::string, std::vector<GraphNode>> nodes;
  /// For each loop-closure edge of `graph` (in edge order among loop closures), the index of the
  /// closure in the input list it came from.
  std::vector<std::size_t> closure_of_edge;
  /// The index in graph.edges of each loop-closure edge (same order as closure_of_edge).
  std::vector<std::size_t> edge_of_closure;
  std::size_t closures_skipped = 0;  ///< unknown robot or no odometry pose at the stamp
  std::size_t odometry_edges = 0;
  std::size_t segment_breaks = 0;  ///< consecutive nodes left unjoined: a segment starts between
};

/// Two stamps closer than this are one node (the trajectory writers keep 9 decimals; depth.txt
/// usually 6).
constexpr double kSameStampTolerance = 1e-6;

/// Builds the graph. Robots keep the order given (their key characters from
/// robot_key_characters()). Keyframe stamps with no odometry pose are dropped with a warning. A
/// closure naming an unknown robot or a stamp with no odometry pose is skipped with a warning
/// naming `closures_file` and its line, and counted. Throws InputError for a robot with no node.
BuiltPoseGraph build_pose_graph(const std::vector<RobotOdometry>& robots,
                                const std::vector<NumberedClosure>& closures,
                                const std::filesystem::path& closures_file,
                                const PoseGraphNoise& noise);

/// diag(1/sigma_t^2 x3, 1/sigma_r^2 x3): per-axis noise in metres and radians, in g2o's order.
Eigen::Matrix<double, 6, 6> diagonal_information(double sigma_t, double sigma_r);
/// Information of an odometry edge spanning path length `path_m` (PoseGraphNoise's random walk).
Eigen::Matrix<double, 6, 6> odometry_information(const PoseGraphNoise& noise, double path_m);
Eigen::Matrix<double, 6, 6> loop_closure_information(const PoseGraphNoise& noise);

}  // namespace mm::pipeline
