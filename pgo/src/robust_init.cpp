// Robust distributed initialisation of Kimera-Multi (seed section 3.1 (1)).

#include "multimesh/pgo/robust_init.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <set>

#include "graph_checks.h"
#include "multimesh/data/pose.h"
#include "multimesh/pgo/gnc.h"

namespace mm::pgo {
namespace {

std::string robot_name(char robot) {
  if (robot >= 33 && robot < 127) return std::string(1, robot);
  return std::to_string(static_cast<int>(static_cast<unsigned char>(robot)));
}

struct Candidate {
  Pose T_a_b;                      // eq. 4: X_ai Z X_bj^-1
  Eigen::Vector3d x_b;             // position of b_j in frame B
  Eigen::Vector3d y_a;             // position of b_j as a_i's closure puts it in frame A
  std::vector<std::size_t> edges;  // the closure and its exact duplicates
};

// Given rotation weights, the minimiser of sum_k w_k |R - R_k|_F^2 is the projection of the
// weighted mean rotation onto SO(3); given R, the minimiser of sum_k w_k |R x_k + t - y_k|^2 is
// the weighted mean of y_k - R x_k.
Pose weighted_average(const std::vector<Candidate>& candidates, const std::vector<double>& w) {
  Eigen::Matrix3d R_sum = Eigen::Matrix3d::Zero();
  double w_sum = 0;
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    R_sum += w[k] * candidates[k].T_a_b.linear();
    w_sum += w[k];
  }
  Pose T = Pose::Identity();
  if (w_sum <= 0) return T;
  T.linear() = project_to_so3(R_sum);
  Eigen::Vector3d t_sum = Eigen::Vector3d::Zero();
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    t_sum += w[k] * (candidates[k].y_a - T.linear() * candidates[k].x_b);
  }
  T.translation() = t_sum / w_sum;
  return T;
}

struct Average {
  Pose T = Pose::Identity();
  std::vector<double> weights;
  int inliers = 0;
};

// The residual of eq. 6 of every candidate against X, scaled so that the acceptance region is
// r^2 <= 1:
//   |R - R_k|_F^2 / s_R^2 + |R x_k + t - y_k|^2 / s_t^2:
// the chordal rotation distance, and the translation error measured where the closure is (the
// distance between b_j placed by X and b_j placed by a_i's closure). Measuring it there, rather
// than as |t - t_k|, makes the estimate independent of where each robot's frame origin lies (a
// lever arm |t_b| times the candidates' rotation scatter otherwise biases it).
struct Scales {
  double s_R = 1;
  double s_t = 1;
};
constexpr double kThresholdSq = 1.0;

std::vector<double> scaled_residuals(const std::vector<Candidate>& candidates, const Pose& T,
                                     const Scales& s) {
  std::vector<double> r2(candidates.size());
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    const Candidate& c = candidates[k];
    r2[k] = (T.linear() - c.T_a_b.linear()).squaredNorm() / (s.s_R * s.s_R) +
            (T * c.x_b - c.y_a).squaredNorm() / (s.s_t * s.s_t);
  }
  return r2;
}

// Eq. 5's truncated least-squares cost: sum_k min(r_k^2, c^2).
double tls_cost(const std::vector<double>& r2) {
  double f = 0;
  for (double r : r2) f += std::min(r, kThresholdSq);
  return f;
}

std::vector<double> inlier_weights(const std::vector<double>& r2) {
  std::vector<double> w(r2.size());
  for (std::size_t k = 0; k < r2.size(); ++k) w[k] = r2[k] <= kThresholdSq ? 1.0 : 0.0;
  return w;
}

// Eq. 5 by GNC: closed-form weighted average, closed-form TLS weights, mu *= 1.4, from the
// least-squares average of all candidates.
Pose gnc_average(const std::vector<Candidate>& candidates, const Scales& scales,
                 const GncSchedule& schedule) {
  std::vector<double> weights(candidates.size(), 1.0);
  Pose T = weighted_average(candidates, weights);
  std::vector<double> r2 = scaled_residuals(candidates, T, scales);
  double mu = tls_initial_mu(r2, kThresholdSq);
  for (int step = 0; mu > 0 && step < schedule.max_iterations; ++step) {
    for (std::size_t k = 0; k < r2.size(); ++k) weights[k] = tls_weight(r2[k], kThresholdSq, mu);
    if (std::all_of(weights.begin(), weights.end(), [](double w) { return w <= 0; })) {
      break;  // every candidate disagrees with every other at this mu: no consensus
    }
    T = weighted_average(candidates, weights);
    r2 = scaled_residuals(candidates, T, scales);
    if (tls_weights_converged(weights, schedule.weight_tolerance)) break;
    mu *= schedule.mu_factor;
  }
  for (double& w : weights) w = w >= 0.5 ? 1.0 : 0.0;
  return weighted_average(candidates, weights);
}

// Eq. 5 by exhaustive consensus: every candidate's own transform is a hypothesis; the one whose
// acceptance region holds the most candidates (ties: the lower TLS cost) is refined by averaging
// those candidates and re-selecting them until the set stops changing. Why beside GNC: a pair has
// few candidates (2-20 here), so trying each is cheap, while GNC starts from the least-squares
// average, which one random outlier among four noisy true candidates (15 degrees scatter in the
// 9-robot sets) drags far enough to lose the true consensus.
Pose consensus_average(const std::vector<Candidate>& candidates, const Scales& scales) {
  std::size_t best = 0;
  int best_support = -1;
  double best_cost = 0;
  for (std::size_t h = 0; h < candidates.size(); ++h) {
    const std::vector<double> r2 = scaled_residuals(candidates, candidates[h].T_a_b, scales);
    const int support = static_cast<int>(
        std::count_if(r2.begin(), r2.end(), [](double r) { return r <= kThresholdSq; }));
    const double cost = tls_cost(r2);
    if (support > best_support || (support == best_support && cost < best_cost)) {
      best = h;
      best_support = support;
      best_cost = cost;
    }
  }
  std::vector<double> weights =
      inlier_weights(scaled_residuals(candidates, candidates[best].T_a_b, scales));
  Pose T = weighted_average(candidates, weights);
  for (int round = 0; round < 10; ++round) {
    const std::vector<double> next = inlier_weights(scaled_residuals(candidates, T, scales));
    if (next == weights || std::none_of(next.begin(), next.end(), [](double w) { return w > 0; }))
      break;
    weights = next;
    T = weighted_average(candidates, weights);
  }
  return T;
}

// Eq. 5-6: robust pose averaging with a truncated least-squares cost. Of the GNC and the consensus
// estimates the one with the lower TLS cost is kept; the final transform is the plain average of
// its inliers, re-checked against it.
Average robust_average(const std::vector<Candidate>& candidates, const Scales& scales,
                       const GncSchedule& schedule) {
  const Pose by_gnc = gnc_average(candidates, scales, schedule);
  const Pose by_consensus = consensus_average(candidates, scales);
  const bool gnc_better = tls_cost(scaled_residuals(candidates, by_gnc, scales)) <
                          tls_cost(scaled_residuals(candidates, by_consensus, scales));
  const Pose T0 = gnc_better ? by_gnc : by_consensus;
  Average out;
  const std::vector<double> binary = inlier_weights(scaled_residuals(candidates, T0, scales));
  out.T = weighted_average(candidates, binary);
  const std::vector<double> r2 = scaled_residuals(candidates, out.T, scales);
  out.weights.resize(candidates.size());
  for (std::size_t k = 0; k < candidates.size(); ++k) {
    out.weights[k] = binary[k] > 0 && r2[k] <= kThresholdSq ? 1.0 : 0.0;
    out.inliers += out.weights[k] > 0;
  }
  return out;
}

bool same_pose(const Pose& a, const Pose& b) {
  return (a.matrix() - b.matrix()).cwiseAbs().maxCoeff() < 1e-9;
}

/// Prim's spanning tree from `root` over the usable pairs: repeatedly attach the robot linked to
/// the tree by the usable pair with the most inliers (ties: lower robot ids), composing
/// T_root_b = T_root_a T_a_b. A root that reaches no other robot is placed only when it is the
/// world's root (result.root).
void grow_spanning_tree(char root, RobustInitResult& result) {
  std::map<char, Pose> placed = {{root, Pose::Identity()}};
  while (true) {
    const PairAlignment* best = nullptr;
    bool best_forward = true;
    for (const PairAlignment& p : result.pairs) {
      if (!p.usable) continue;
      const bool has_a = placed.count(p.robot_a) > 0;
      const bool has_b = placed.count(p.robot_b) > 0;
      if (has_a == has_b) continue;
      if (best == nullptr || p.inliers > best->inliers) {
        best = &p;
        best_forward = has_a;
      }
    }
    if (best == nullptr) break;
    if (best_forward) {
      placed[best->robot_b] = placed[best->robot_a] * best->T_a_b;
      result.tree.emplace_back(best->robot_a, best->robot_b);
    } else {
      placed[best->robot_a] = placed[best->robot_b] * best->T_a_b.inverse();
      result.tree.emplace_back(best->robot_b, best->robot_a);
    }
  }
  if (placed.size() == 1 && root != result.root) return;
  for (const auto& [robot, T] : placed) {
    result.T_world_robot[robot] = T;
    result.group_root[robot] = root;
  }
}

using PairCandidates = std::map<std::pair<char, char>, std::vector<Candidate>>;

/// Candidates of eq. 4 per robot pair (a < b): T_A_B = X_ai Z_ai_bj X_bj^-1, with the closure
/// turned round when it was written from b to a; exact duplicates (one per file) counted once.
PairCandidates pair_candidates(const PoseGraph& graph) {
  PairCandidates candidates;
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    const PoseGraphEdge& edge = graph.edges[e];
    if (!edge.is_inter_robot()) continue;
    const bool forward = key_robot(edge.from) < key_robot(edge.to);
    const Key a_key = forward ? edge.from : edge.to;
    const Key b_key = forward ? edge.to : edge.from;
    const Pose Z = forward ? edge.measurement : edge.measurement.inverse();
    const Pose X_b = graph.vertices.at(b_key);
    const Pose Y_a = graph.vertices.at(a_key) * Z;  // b_j's pose in frame A, by the closure
    const Pose T = Y_a * X_b.inverse();
    auto& list = candidates[{key_robot(a_key), key_robot(b_key)}];
    auto duplicate = std::find_if(list.begin(), list.end(), [&](const Candidate& c) {
      const PoseGraphEdge& first = graph.edges[c.edges.front()];
      const bool same_ends = (first.from == edge.from && first.to == edge.to) ||
                             (first.from == edge.to && first.to == edge.from);
      return same_ends && same_pose(c.T_a_b, T);
    });
    if (duplicate != list.end()) {
      duplicate->edges.push_back(e);
    } else {
      list.push_back({T, X_b.translation(), Y_a.translation(), {e}});
    }
  }
  return candidates;
}

/// Eq. 5-6 for every pair: the GNC-TLS average of its candidates, usable with enough inliers;
/// each candidate's closures weighted by its TLS weight (0 for an unusable pair).
void average_pairs(const PoseGraph& graph, const PairCandidates& candidates,
                   const RobustInitOptions& options, RobustInitResult& result) {
  const double scene =
      options.scene_extent > 0 ? options.scene_extent : largest_robot_extent(graph);
  const double s_R = 2 * std::sqrt(2.0) * std::sin(0.5 * options.max_rotation_deg * M_PI / 180);
  const double s_t = options.max_translation_fraction * scene;
  for (const auto& [pair, list] : candidates) {
    const Average average = robust_average(list, {s_R, s_t}, options.gnc);
    PairAlignment alignment;
    alignment.robot_a = pair.first;
    alignment.robot_b = pair.second;
    alignment.candidates = static_cast<int>(list.size());
    alignment.inliers = average.inliers;
    alignment.usable = average.inliers >= options.min_inliers;
    alignment.T_a_b = average.T;
    if (alignment.usable) {
      for (std::size_t k = 0; k < list.size(); ++k) {
        for (std::size_t e : list[k].edges) result.edge_weights[e] = average.weights[k];
      }
    } else {
      spdlog::warn(
          "robust init: robots {} and {}: only {} of {} inter-robot closures agree (at least {} "
          "needed); this pair is not used",
          robot_name(pair.first), robot_name(pair.second), average.inliers, list.size(),
          options.min_inliers);
    }
    result.pairs.push_back(alignment);
  }
}

/// Warnings that name the robots left alone and the groups that met none of the root's.
void warn_about_groups(const std::set<char>& robots, const RobustInitResult& result) {
  for (char robot : robots) {
    if (result.T_world_robot.count(robot) > 0) continue;
    spdlog::warn(
        "robust init: robot {} has no usable pair of inter-robot closures with any robot; it "
        "stays in its own frame",
        robot_name(robot));
  }
  for (const auto& [robot, root] : result.group_root) {
    if (robot == root && root != result.root) {
      spdlog::warn(
          "robust init: robot {} and the robots linked to it meet none of robot {}'s group; they "
          "are placed in robot {}'s frame",
          robot_name(root), robot_name(result.root), robot_name(root));
    }
  }
}

/// Inter-robot closures between groups, or touching an unaligned robot, cannot be trusted for
/// initialisation either.
void drop_closures_between_groups(const PoseGraph& graph, RobustInitResult& result) {
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    const PoseGraphEdge& edge = graph.edges[e];
    if (!edge.is_inter_robot()) continue;
    const auto from = result.group_root.find(key_robot(edge.from));
    const auto to = result.group_root.find(key_robot(edge.to));
    if (from == result.group_root.end() || to == result.group_root.end() ||
        from->second != to->second) {
      result.edge_weights[e] = 0;
    }
  }
}

}  // namespace

// The scene's size for the translation threshold: an axis-aligned box would depend on the frame.
double largest_robot_extent(const PoseGraph& graph) {
  std::map<char, std::vector<Eigen::Vector3d>> positions;
  for (const auto& [key, pose] : graph.vertices)
    positions[key_robot(key)].push_back(pose.translation());
  double extent = 0;
  for (const auto& [robot, points] : positions) {
    Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& p : points) centroid += p;
    centroid /= static_cast<double>(points.size());
    double radius = 0;
    for (const Eigen::Vector3d& p : points) radius = std::max(radius, (p - centroid).norm());
    extent = std::max(extent, 2 * radius);
  }
  return extent > 0 ? extent : 1.0;
}

RobustInitResult robust_initialize(const PoseGraph& graph, const RobustInitOptions& options) {
  index_and_check(graph);
  RobustInitResult result;
  result.graph = graph;
  result.edge_weights.assign(graph.edges.size(), 1.0);
  std::set<char> robots;
  for (const auto& [key, pose] : graph.vertices) robots.insert(key_robot(key));
  if (robots.empty()) return result;
  result.root = *robots.begin();
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    if (graph.edges[e].is_inter_robot()) result.edge_weights[e] = 0;  // until a pair uses it
  }
  average_pairs(graph, pair_candidates(graph), options, result);
  // One spanning tree per group, rooted at its lowest robot id: the root's group first.
  for (char robot : robots) {
    if (result.T_world_robot.count(robot) == 0) grow_spanning_tree(robot, result);
  }
  for (char robot : robots) {
    if (result.T_world_robot.count(robot) == 0) result.unaligned_robots.push_back(robot);
  }
  warn_about_groups(robots, result);
  drop_closures_between_groups(graph, result);
  for (auto& [key, pose] : result.graph.vertices) {
    const auto T = result.T_world_robot.find(key_robot(key));
    if (T != result.T_world_robot.end()) pose = T->second * pose;
  }
  return result;
}

}  // namespace mm::pgo
