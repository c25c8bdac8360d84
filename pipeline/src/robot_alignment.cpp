#include "multimesh/pipeline/robot_alignment.h"

#include <spdlog/spdlog.h>

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <set>

namespace mm::pipeline {
namespace {

struct Candidate {
  Pose T_oa_ob;          ///< robot b's odometry frame in robot a's
  std::size_t edge = 0;  ///< index in graph.edges
};

struct PairAlignment {
  std::string a, b;  ///< a before b in robot order
  Pose T_oa_ob = Pose::Identity();
  std::vector<std::size_t> inlier_edges;
};

/// Nearest rotation to the mean of rotation matrices (the chordal L2 mean).
Eigen::Matrix3d chordal_mean(const std::vector<Eigen::Matrix3d>& rotations) {
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (const auto& R : rotations) sum += R;
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(sum, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

std::optional<PairAlignment> align_pair(const std::string& a, const std::string& b,
                                        const std::vector<Candidate>& candidates,
                                        const AlignmentOptions& options) {
  const double max_angle = options.max_rotation_deg * M_PI / 180.0;
  std::vector<std::size_t> best;
  for (std::size_t c = 0; c < candidates.size(); ++c) {
    std::vector<std::size_t> consistent;
    for (std::size_t d = 0; d < candidates.size(); ++d) {
      const Pose& x = candidates[c].T_oa_ob;
      const Pose& y = candidates[d].T_oa_ob;
      if (rotation_angle_between(x, y) <= max_angle &&
          (x.translation() - y.translation()).norm() <= options.max_translation_m) {
        consistent.push_back(d);
      }
    }
    if (consistent.size() > best.size()) best = consistent;  // ties: the earliest candidate
  }
  if (static_cast<int>(best.size()) < options.min_inliers) return std::nullopt;
  PairAlignment pair{a, b, Pose::Identity(), {}};
  std::vector<Eigen::Matrix3d> rotations;
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  for (std::size_t c : best) {
    rotations.push_back(candidates[c].T_oa_ob.rotation());
    t += candidates[c].T_oa_ob.translation();
    pair.inlier_edges.push_back(candidates[c].edge);
  }
  pair.T_oa_ob.linear() = chordal_mean(rotations);
  pair.T_oa_ob.translation() = t / double(best.size());
  return pair;
}

}  // namespace

RobotAlignment align_robots(const BuiltPoseGraph& built, const std::vector<std::string>& order,
                            const AlignmentOptions& options) {
  const PoseGraph& graph = built.graph;
  std::map<char, std::string> id_of_char;
  std::map<std::string, std::size_t> rank;
  for (std::size_t i = 0; i < order.size(); ++i) {
    id_of_char[built.key_characters.at(order[i])] = order[i];
    rank[order[i]] = i;
  }
  RobotAlignment out;
  out.initialization_weights.assign(graph.edges.size(), 0.0);

  // Candidates per robot pair (a before b in robot order).
  std::map<std::pair<std::string, std::string>, std::vector<Candidate>> candidates;
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    const PoseGraphEdge& edge = graph.edges[e];
    if (edge.kind == EdgeKind::kOdometry) out.initialization_weights[e] = 1.0;
    if (edge.kind != EdgeKind::kLoopClosure || !edge.is_inter_robot()) continue;
    ++out.inter_robot_closures;
    const std::string ri = id_of_char.at(key_robot(edge.from));
    const std::string rj = id_of_char.at(key_robot(edge.to));
    // X_i Z X_j^-1 = T_oi_oj: robot j's odometry frame in robot i's.
    Pose T = graph.vertices.at(edge.from) * edge.measurement * graph.vertices.at(edge.to).inverse();
    if (rank[ri] < rank[rj]) {
      candidates[{ri, rj}].push_back({T, e});
    } else {
      candidates[{rj, ri}].push_back({T.inverse(), e});
    }
  }
  std::vector<PairAlignment> pairs;
  for (const auto& [key, list] : candidates) {
    auto pair = align_pair(key.first, key.second, list, options);
    if (pair) {
      spdlog::info("alignment: robots {}-{}: {} of {} inter-robot closures consistent", key.first,
                   key.second, pair->inlier_edges.size(), list.size());
      pairs.push_back(std::move(*pair));
    } else {
      spdlog::warn(
          "alignment: robots {}-{}: fewer than {} consistent closures among {}; pair not "
          "used for the initial placement",
          key.first, key.second, options.min_inliers, list.size());
    }
  }

  // Spanning tree from the first robot: repeatedly take the strongest pair joining a placed robot
  // to an unplaced one (most inliers, then robot order), as a maximum spanning tree.
  for (const std::string& id : order) {
    out.T_world_odom[id] = Pose::Identity();
    out.initialised[id] = false;
  }
  if (order.empty()) return out;
  out.initialised[order.front()] = true;
  std::vector<bool> used(pairs.size(), false);
  for (;;) {
    int best = -1;
    for (std::size_t p = 0; p < pairs.size(); ++p) {
      const bool ia = out.initialised[pairs[p].a], ib = out.initialised[pairs[p].b];
      if (used[p] || ia == ib) continue;
      if (best < 0 || pairs[p].inlier_edges.size() > pairs[best].inlier_edges.size()) {
        best = static_cast<int>(p);
      }
    }
    if (best < 0) break;
    const PairAlignment& p = pairs[best];
    used[best] = true;
    if (out.initialised[p.a]) {
      out.T_world_odom[p.b] = out.T_world_odom[p.a] * p.T_oa_ob;
      out.initialised[p.b] = true;
    } else {
      out.T_world_odom[p.a] = out.T_world_odom[p.b] * p.T_oa_ob.inverse();
      out.initialised[p.a] = true;
    }
  }
  // Consistent closures of every pair whose robots are both placed (not only tree pairs: a
  // consistent closure of a non-tree pair also agrees with the tree up to drift).
  for (const PairAlignment& p : pairs) {
    if (!out.initialised[p.a] || !out.initialised[p.b]) continue;
    for (std::size_t e : p.inlier_edges) out.initialization_weights[e] = 1.0;
    out.inter_robot_consistent += p.inlier_edges.size();
  }
  for (const std::string& id : order) {
    if (!out.initialised[id]) {
      spdlog::warn(
          "alignment: robot {} shares no consistent closures with the others; it stays "
          "in its own odometry frame",
          id);
    }
  }
  return out;
}

PoseGraph place_in_world(const BuiltPoseGraph& built, const RobotAlignment& alignment) {
  PoseGraph graph = built.graph;
  for (const auto& [id, nodes] : built.nodes) {
    const Pose& T = alignment.T_world_odom.at(id);
    for (const GraphNode& n : nodes) graph.vertices[n.key] = T * n.T_odom_camera;
  }
  return graph;
}

}  // namespace mm::pipeline
