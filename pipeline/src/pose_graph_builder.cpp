// The multi-robot pose graph (seed section 3.1 (2)): odometry edges from each robot's own
// estimate, loop closures from the dataset, nodes at exactly the frames the closures name.

#include "multimesh/pipeline/pose_graph_builder.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <set>

#include "multimesh/data/error.h"

namespace mm::pipeline {
namespace fs = std::filesystem;

std::map<std::string, char> robot_key_characters(const std::vector<std::string>& robot_ids) {
  std::map<std::string, char> characters;
  std::set<char> used;
  bool single_characters = true;
  for (const std::string& id : robot_ids) {
    if (id.size() != 1 || !std::isalnum(static_cast<unsigned char>(id[0])) ||
        !used.insert(id[0]).second) {
      single_characters = false;
      break;
    }
  }
  if (single_characters) {
    for (const std::string& id : robot_ids) characters[id] = id[0];
    return characters;
  }
  constexpr std::size_t kLetters = 26;
  if (robot_ids.size() > 2 * kLetters) {
    throw InputError("robot ids: " + std::to_string(robot_ids.size()) +
                     " robots with multi-character ids; at most 52 can be given key characters");
  }
  for (std::size_t i = 0; i < robot_ids.size(); ++i) {
    characters[robot_ids[i]] = static_cast<char>(i < kLetters ? 'a' + i : 'A' + (i - kLetters));
  }
  return characters;
}

std::vector<NumberedClosure> read_numbered_closures(const fs::path& file) {
  std::vector<NumberedClosure> numbered;
  for (const LoopClosure& closure : read_loop_closures(file)) {
    numbered.push_back({closure, closure.line, std::nullopt});
  }
  return numbered;
}

namespace {

/// Length of the odometry path between two stamps (both with a pose).
double path_length(const Trajectory& odometry, double from, double to) {
  const auto& poses = odometry.poses();
  Eigen::Vector3d last = odometry.at(from)->translation();
  double length = 0;
  auto it = std::upper_bound(poses.begin(), poses.end(), from,
                             [](double t, const StampedPose& p) { return t < p.timestamp; });
  for (; it != poses.end() && it->timestamp < to; ++it) {
    length += (it->pose.translation() - last).norm();
    last = it->pose.translation();
  }
  return length + (odometry.at(to)->translation() - last).norm();
}

struct StampRequest {
  double stamp;
  bool keyframe;
};

/// Sorted stamps merged within kSameStampTolerance (a keyframe flag survives the merge).
std::vector<GraphNode> merge_stamps(std::vector<StampRequest> requests, const Trajectory& odometry,
                                    char character) {
  std::sort(requests.begin(), requests.end(),
            [](const StampRequest& a, const StampRequest& b) { return a.stamp < b.stamp; });
  std::vector<GraphNode> nodes;
  for (const StampRequest& r : requests) {
    if (!nodes.empty() && r.stamp - nodes.back().stamp <= kSameStampTolerance) {
      nodes.back().keyframe = nodes.back().keyframe || r.keyframe;
      continue;
    }
    GraphNode node;
    node.stamp = r.stamp;
    node.T_odom_camera = *odometry.at(r.stamp);
    node.keyframe = r.keyframe;
    node.key = make_key(character, nodes.size());
    nodes.push_back(node);
  }
  return nodes;
}

/// Whether a segment of the odometry starts in (from, to]: the odometry between the two stamps
/// is not a measured motion.
bool segment_starts_between(const std::vector<double>& starts, double from, double to) {
  const auto first_after = std::upper_bound(starts.begin(), starts.end(), from);
  return first_after != starts.end() && *first_after <= to + kSameStampTolerance;
}

/// Index of the node at `stamp` (one exists: every closure stamp was made a node).
std::size_t node_at(const std::vector<GraphNode>& nodes, double stamp) {
  auto it = std::lower_bound(nodes.begin(), nodes.end(), stamp - kSameStampTolerance,
                             [](const GraphNode& n, double t) { return n.stamp < t; });
  return static_cast<std::size_t>(it - nodes.begin());
}

}  // namespace

Eigen::Matrix<double, 6, 6> diagonal_information(double sigma_t, double sigma_r) {
  Eigen::Matrix<double, 6, 1> d;
  d << Eigen::Vector3d::Constant(1.0 / (sigma_t * sigma_t)),
      Eigen::Vector3d::Constant(1.0 / (sigma_r * sigma_r));
  return d.asDiagonal();
}

Eigen::Matrix<double, 6, 6> odometry_information(const PoseGraphNoise& noise, double path_m) {
  const double d = std::max(path_m, 0.0);
  const double st = std::sqrt(noise.odometry_translation_sigma * noise.odometry_translation_sigma +
                              noise.odometry_translation_sigma_per_sqrt_m *
                                  noise.odometry_translation_sigma_per_sqrt_m * d);
  const double sr = std::sqrt(noise.odometry_rotation_sigma * noise.odometry_rotation_sigma +
                              noise.odometry_rotation_sigma_per_sqrt_m *
                                  noise.odometry_rotation_sigma_per_sqrt_m * d);
  return diagonal_information(st, sr);
}

Eigen::Matrix<double, 6, 6> loop_closure_information(const PoseGraphNoise& noise) {
  return diagonal_information(noise.loop_translation_sigma, noise.loop_rotation_sigma);
}

namespace {

using RobotsById = std::map<std::string, const RobotOdometry*>;

/// Where a closure came from, for messages: file:line, or the frames of a detected one.
std::string closure_origin(const NumberedClosure& c, const fs::path& closures_file) {
  const LoopClosure& lc = c.closure;
  if (c.line > 0) return closures_file.string() + ":" + std::to_string(c.line);
  return "detected closure " + lc.robot_i + " " + std::to_string(lc.stamp_i) + " - " + lc.robot_j +
         " " + std::to_string(lc.stamp_j);
}

/// Whether the graph can hold the closure: both robots known, an odometry pose at both stamps,
/// two different frames. Warns naming the closure if not.
bool closure_usable(const NumberedClosure& c, const RobotsById& robots,
                    const fs::path& closures_file) {
  const LoopClosure& lc = c.closure;
  const std::pair<const std::string*, double> ends[2] = {{&lc.robot_i, lc.stamp_i},
                                                         {&lc.robot_j, lc.stamp_j}};
  for (const auto& [id, stamp] : ends) {
    const auto robot = robots.find(*id);
    if (robot == robots.end()) {
      spdlog::warn("{}: loop closure names robot '{}', which is not in the dataset; skipped",
                   closure_origin(c, closures_file), *id);
      return false;
    }
    if (!robot->second->odometry.at(stamp)) {
      spdlog::warn(
          "{}: loop closure names robot '{}' at stamp {:.6f}, where its odometry has no pose; "
          "skipped",
          closure_origin(c, closures_file), *id, stamp);
      return false;
    }
  }
  if (lc.robot_i == lc.robot_j && std::abs(lc.stamp_i - lc.stamp_j) <= kSameStampTolerance) {
    spdlog::warn("{}: loop closure joins a frame to itself; skipped",
                 closure_origin(c, closures_file));
    return false;
  }
  return true;
}

/// The robot's nodes (its keyframes and the closure frames in `requests`) and the odometry edges
/// between consecutive ones, except across a segment start.
void add_robot(const RobotOdometry& robot, std::vector<StampRequest> requests,
               const PoseGraphNoise& noise, BuiltPoseGraph& built) {
  for (double stamp : robot.keyframe_stamps) {
    if (robot.odometry.at(stamp)) {
      requests.push_back({stamp, true});
    } else {
      spdlog::warn("robot {}: keyframe at stamp {:.6f} has no odometry pose; dropped", robot.id,
                   stamp);
    }
  }
  if (requests.empty()) {
    throw InputError("robot " + robot.id + ": no keyframe has an odometry pose");
  }
  std::vector<GraphNode> nodes =
      merge_stamps(std::move(requests), robot.odometry, built.key_characters.at(robot.id));
  for (std::size_t i = 0; i < nodes.size(); ++i) {
    built.graph.vertices[nodes[i].key] = nodes[i].T_odom_camera;
    if (i == 0) continue;
    if (segment_starts_between(robot.segment_starts, nodes[i - 1].stamp, nodes[i].stamp)) {
      ++built.segment_breaks;
      continue;
    }
    PoseGraphEdge edge;
    edge.from = nodes[i - 1].key;
    edge.to = nodes[i].key;
    edge.measurement = nodes[i - 1].T_odom_camera.inverse() * nodes[i].T_odom_camera;
    edge.information = odometry_information(
        noise, path_length(robot.odometry, nodes[i - 1].stamp, nodes[i].stamp));
    edge.kind = EdgeKind::kOdometry;
    built.graph.edges.push_back(edge);
    ++built.odometry_edges;
  }
  built.nodes[robot.id] = std::move(nodes);
}

/// The closure as an edge between the nodes at its stamps, weighed by its measured information
/// where it has one.
void add_closure(const NumberedClosure& c, std::size_t index, const PoseGraphNoise& noise,
                 BuiltPoseGraph& built) {
  const LoopClosure& lc = c.closure;
  const auto& nodes_i = built.nodes.at(lc.robot_i);
  const auto& nodes_j = built.nodes.at(lc.robot_j);
  PoseGraphEdge edge;
  edge.from = nodes_i[node_at(nodes_i, lc.stamp_i)].key;
  edge.to = nodes_j[node_at(nodes_j, lc.stamp_j)].key;
  edge.measurement = lc.T_ci_cj;
  edge.information = c.information.value_or(loop_closure_information(noise));
  edge.kind = EdgeKind::kLoopClosure;
  built.edge_of_closure.push_back(built.graph.edges.size());
  built.closure_of_edge.push_back(index);
  built.graph.edges.push_back(edge);
}

}  // namespace

BuiltPoseGraph build_pose_graph(const std::vector<RobotOdometry>& robots,
                                const std::vector<NumberedClosure>& closures,
                                const fs::path& closures_file, const PoseGraphNoise& noise) {
  BuiltPoseGraph built;
  std::vector<std::string> ids;
  RobotsById by_id;
  for (const RobotOdometry& r : robots) {
    ids.push_back(r.id);
    by_id[r.id] = &r;
  }
  built.key_characters = robot_key_characters(ids);
  // Which closures can be used, and the stamps they add as nodes.
  std::map<std::string, std::vector<StampRequest>> requests;
  std::vector<bool> usable(closures.size(), false);
  for (std::size_t c = 0; c < closures.size(); ++c) {
    usable[c] = closure_usable(closures[c], by_id, closures_file);
    if (!usable[c]) {
      ++built.closures_skipped;
      continue;
    }
    const LoopClosure& lc = closures[c].closure;
    requests[lc.robot_i].push_back({lc.stamp_i, false});
    requests[lc.robot_j].push_back({lc.stamp_j, false});
  }
  for (const RobotOdometry& robot : robots) {
    add_robot(robot, std::move(requests[robot.id]), noise, built);
  }
  // Loop-closure edges, in input order.
  for (std::size_t c = 0; c < closures.size(); ++c) {
    if (usable[c]) add_closure(closures[c], c, noise, built);
  }
  return built;
}

}  // namespace mm::pipeline
