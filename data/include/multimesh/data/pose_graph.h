#pragma once
// Pose graphs: poses keyed by robot and index, odometry and loop-closure edges with information.

#include <Eigen/Core>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "multimesh/data/pose.h"

namespace mm {

/// A 64-bit pose key compatible with GTSAM symbols: the robot's character in the top byte, the pose
/// index in the low 56 bits. Single-robot graphs with plain integer ids have robot character 0.
using Key = std::uint64_t;

constexpr Key make_key(char robot, std::uint64_t index) {
  return (Key(static_cast<unsigned char>(robot)) << 56) | (index & ((Key(1) << 56) - 1));
}
constexpr char key_robot(Key key) { return static_cast<char>(key >> 56); }
constexpr std::uint64_t key_index(Key key) { return key & ((Key(1) << 56) - 1); }

enum class EdgeKind {
  kOdometry,     ///< between consecutive poses of one robot: a known inlier
  kLoopClosure,  ///< any other measurement (intra- or inter-robot): may be an outlier
};

/// One relative-pose measurement T_from_to with its 6x6 information matrix, ordered
/// (translation, rotation) as g2o's EDGE_SE3:QUAT writes it.
struct PoseGraphEdge {
  Key from = 0;
  Key to = 0;
  Pose measurement = Pose::Identity();
  Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Identity();
  EdgeKind kind = EdgeKind::kLoopClosure;

  bool is_inter_robot() const { return key_robot(from) != key_robot(to); }
};

struct PoseGraph {
  std::map<Key, Pose> vertices;  ///< ordered by key, hence by robot then index
  std::vector<PoseGraphEdge> edges;
};

/// Classifies an edge between the same robot's consecutive indices as odometry, anything else as a
/// loop closure. Used when reading g2o, which does not say which is which.
EdgeKind classify_edge(Key from, Key to);

}  // namespace mm
