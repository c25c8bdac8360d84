#include "multimesh/pipeline/robot_alignment.h"

#include <utility>

namespace mm::pipeline {

RobotAlignment align_robots(const BuiltPoseGraph& built, const pgo::RobustInitOptions& options) {
  const PoseGraph& graph = built.graph;
  pgo::RobustInitResult init = pgo::robust_initialize(graph, options);

  RobotAlignment out;
  std::map<char, std::string> id_of;
  for (const auto& [id, character] : built.key_characters) id_of[character] = id;
  for (const auto& [id, character] : built.key_characters) {
    const auto placed = init.T_world_robot.find(character);
    const bool aligned = placed != init.T_world_robot.end();
    out.T_world_odom[id] = aligned ? placed->second : Pose::Identity();
    out.initialised[id] = aligned;
    if (aligned) out.group_root[id] = id_of.at(init.group_root.at(character));
  }
  const auto aligned = [&](char robot) { return init.T_world_robot.count(robot) > 0; };

  // The chordal start trusts odometry and the inter-robot closures the pair averaging kept between
  // placed robots; intra-robot closures get 0 there (one may be an outlier too, and within a robot
  // the odometry chain is the safe start). GNC still judges every closure afterwards.
  out.initialization_weights.assign(graph.edges.size(), 0.0);
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    const PoseGraphEdge& edge = graph.edges[e];
    if (edge.kind == EdgeKind::kOdometry) {
      out.initialization_weights[e] = 1.0;
      continue;
    }
    if (!edge.is_inter_robot()) continue;
    ++out.inter_robot_closures;
    if (init.edge_weights[e] > 0 && aligned(key_robot(edge.from)) && aligned(key_robot(edge.to))) {
      out.initialization_weights[e] = 1.0;
      ++out.inter_robot_consistent;
    }
  }
  out.graph = std::move(init.graph);
  return out;
}

}  // namespace mm::pipeline
