// Block-coordinate descent over ranks (distributed_descent.h).

#include "distributed_descent.h"

#include <algorithm>
#include <cmath>

#include "distributed_cg.h"
#include "relaxation_systems.h"

namespace mm::pgo {
namespace {}  // namespace

Descent::Descent(LocalGraph& local, Exchange& exchange, const std::vector<Key>& anchors)
    : local_(local),
      exchange_(exchange),
      index_(index_and_check(local.graph)),
      edge_info_(all_edge_weights(local.graph)),
      colour_(rank_colours(local, exchange)) {
  for (const PoseGraphEdge& edge : local.graph.edges) measurements_.push_back(edge.measurement);
  std::vector<int> fixed;
  for (std::size_t v = 0; v < index_.keys.size(); ++v) {
    const Key key = index_.keys[v];
    if (!local.owns(key) || std::binary_search(anchors.begin(), anchors.end(), key))
      fixed.push_back(static_cast<int>(v));
  }
  problem_ = std::make_unique<ChordalProblem>(local.graph, index_, edge_info_, fixed);
  colours_ = *std::max_element(colour_.begin(), colour_.end()) + 1;
}

Descent::~Descent() = default;

std::vector<Pose> Descent::local_poses() const {
  std::vector<Pose> poses;
  poses.reserve(index_.keys.size());
  for (Key key : index_.keys) poses.push_back(local_.graph.vertices.at(key));
  return poses;
}

std::map<Key, Pose> Descent::own_poses() const {
  std::map<Key, Pose> own;
  for (const auto& [key, pose] : local_.graph.vertices) {
    if (local_.owns(key)) own.emplace(key, pose);
  }
  return own;
}

void Descent::set_own_poses(const std::map<Key, Pose>& own) {
  for (const auto& [key, pose] : own) local_.graph.vertices.at(key) = pose;
  if (exchange_.size() > 1) exchange_boundary(local_, exchange_);
}

template <typename Solve>
void Descent::by_colour(Solve&& solve) {
  for (int c = 0; c < colours_; ++c) {
    if (colour_[exchange_.rank()] == c) solve();
    if (exchange_.size() > 1) exchange_boundary(local_, exchange_);
  }
  ++sweeps_;
}

std::vector<double> Descent::edge_costs() const {
  std::vector<double> costs(local_.graph.edges.size());
  for (std::size_t e = 0; e < costs.size(); ++e) {
    // The weights were read from the information once (edge_info_), not at every evaluation.
    const PoseGraphEdge& edge = local_.graph.edges[e];
    costs[e] =
        chordal_edge_cost(local_.graph.vertices.at(edge.from), local_.graph.vertices.at(edge.to),
                          edge.measurement, edge_info_[e]);
  }
  return costs;
}

double Descent::cost(const std::vector<double>& costs, const std::vector<double>& weights) {
  double f = 0;
  for (std::size_t e = 0; e < costs.size(); ++e) {
    if (local_.counted[e]) f += weights[e] * costs[e];
  }
  return sum_over_ranks(f, exchange_);
}

void Descent::sweep(const std::vector<double>& weights, int lm_iterations, double lm_tolerance,
                    int newton_iterations) {
  by_colour([&] {
    problem_->set_poses(local_poses());
    problem_->set_edge_weights(weights);
    iterations_ += problem_->solve(lm_iterations, lm_tolerance, false).iterations;
    if (newton_iterations > 0) iterations_ += problem_->refine(newton_iterations).iterations;
    const std::vector<Pose> poses = problem_->poses();
    for (std::size_t v = 0; v < index_.keys.size(); ++v) {
      if (local_.owns(index_.keys[v])) local_.graph.vertices.at(index_.keys[v]) = poses[v];
    }
  });
}

// Each sweep starts from Y = X_k + gamma_k (X_k - X_k-1), moved back onto SE(3), with
// gamma_k = (t_k - 1) / t_k+1 and t_k+1 = (1 + sqrt(1 + 4 t_k^2)) / 2. A sweep that raises the
// cost is undone and the momentum restarts (adaptive restart), so the cost never rises; when even
// a plain sweep raises it, the cost is at its rounding floor. Why momentum: plain block-coordinate
// descent converges linearly at a rate set by how strongly the blocks are coupled; the 49-robot
// grid on 2 ranks took more than 5,000 sweeps to come within 1e-4 of the optimum, and 515 with
// momentum to come within 1e-11.
double Descent::converge(const std::vector<double>& weights, int lm_iterations, double lm_tolerance,
                         int newton_iterations, double tolerance, int max_sweeps) {
  double f_previous = cost(edge_costs(), weights);
  std::map<Key, Pose> x_before = own_poses();
  double t = 1;
  for (int k = 0; k < max_sweeps; ++k) {
    const double t_next = 0.5 * (1 + std::sqrt(1 + 4 * t * t));
    const double gamma = (t - 1) / t_next;
    const std::map<Key, Pose> x_now = own_poses();
    if (gamma > 0) extrapolate(x_now, x_before, gamma);
    sweep(weights, lm_iterations, lm_tolerance, newton_iterations);
    const double f = cost(edge_costs(), weights);
    if (f > f_previous) {
      set_own_poses(x_now);
      if (gamma == 0) break;
      t = 1;
      x_before = x_now;
      continue;
    }
    const bool flat = f_previous - f <= tolerance * std::max(f_previous, 1e-300);
    f_previous = f;
    x_before = x_now;
    t = t_next;
    if (flat) break;
  }
  return f_previous;
}

void Descent::extrapolate(const std::map<Key, Pose>& x, const std::map<Key, Pose>& x_before,
                          double gamma) {
  for (const auto& [key, pose] : x) {
    const Pose& before = x_before.at(key);
    if (pose.matrix() == before.matrix()) continue;  // an anchor, or a pose at rest
    Pose y = Pose::Identity();
    y.linear() = project_to_so3(pose.linear() + gamma * (pose.linear() - before.linear()));
    y.translation() = pose.translation() + gamma * (pose.translation() - before.translation());
    local_.graph.vertices.at(key) = y;
  }
  if (exchange_.size() > 1) exchange_boundary(local_, exchange_);
}

// ---- the chordal relaxation

void Descent::reset_relaxation() { rows_.clear(); }

// Every rank's own and boundary vertices are unknowns of its local system, so that the rows of
// its own ones are the whole graph's (distributed_cg.h); only the vertices in `fixed_keys` keep
// their values.
void Descent::relax(const std::vector<double>& weights, const std::vector<Key>& fixed_keys) {
  std::vector<int> fixed;
  for (std::size_t v = 0; v < index_.keys.size(); ++v) {
    if (std::binary_search(fixed_keys.begin(), fixed_keys.end(), index_.keys[v]))
      fixed.push_back(static_cast<int>(v));
  }
  if (rows_.empty()) {
    for (Key key : index_.keys) rows_.push_back(local_.graph.vertices.at(key).linear().transpose());
  }
  const Unknowns u = number_unknowns(index_.keys.size(), fixed);
  if (max_over_ranks(u.count, exchange_) == 0) return;
  int iterations = 0;

  // Rotations, unconstrained, from the previous solution; then projected onto SO(3).
  std::vector<Pose> poses = local_poses();
  const RelaxationInput rotations_in{
      index_.edge_vertices, edge_info_, measurements_, poses, weights, &rows_};
  Eigen::MatrixXd start(3 * u.count, 3);
  for (std::size_t v = 0; v < rows_.size(); ++v) {
    if (u.of_vertex[v] >= 0) start.middleRows<3>(3 * u.of_vertex[v]) = rows_[v];
  }
  const Eigen::MatrixXd x = solve_over_ranks(rotation_system(rotations_in, u), u, 3, index_, local_,
                                             exchange_, start, &iterations);
  cg_iterations_ += iterations;
  std::vector<Eigen::Matrix3d> rotations(index_.keys.size());
  for (std::size_t v = 0; v < rows_.size(); ++v) {
    const int k = u.of_vertex[v];
    if (k >= 0) rows_[v] = x.middleRows<3>(3 * k);
    rotations[v] = k >= 0 ? project_to_so3(rows_[v].transpose()) : poses[v].linear();
  }

  // Translations given them.
  const RelaxationInput translations_in{index_.edge_vertices, edge_info_, measurements_, poses,
                                        weights};
  Eigen::MatrixXd previous(u.count, 3);
  for (std::size_t v = 0; v < poses.size(); ++v) {
    if (u.of_vertex[v] >= 0) previous.row(u.of_vertex[v]) = poses[v].translation().transpose();
  }
  const Eigen::MatrixXd t = solve_over_ranks(translation_system(translations_in, u, rotations), u,
                                             1, index_, local_, exchange_, previous, &iterations);
  cg_iterations_ += iterations;
  for (std::size_t v = 0; v < poses.size(); ++v) {
    const int k = u.of_vertex[v];
    if (k < 0) continue;
    Pose& pose = local_.graph.vertices.at(index_.keys[v]);
    pose.linear() = rotations[v];
    pose.translation() = t.row(k).transpose();
  }
}

}  // namespace mm::pgo
