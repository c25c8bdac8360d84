// Block-coordinate descent over ranks (distributed_descent.h).

#include "distributed_descent.h"

#include <algorithm>
#include <cmath>

#include "relaxation_systems.h"

namespace mm::pgo {
namespace {

// A linear block Gauss-Seidel over colours stops when a sweep lowers its cost by less than this
// relatively: the blocks' own solves are good to about 1e-10 (solve_iterative_system).
constexpr double kRelaxationTolerance = 1e-12;
constexpr int kMaxRelaxationSweeps = 2000;

}  // namespace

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
    const PoseGraphEdge& edge = local_.graph.edges[e];
    costs[e] = chordal_edge_cost(local_.graph.vertices.at(edge.from),
                                 local_.graph.vertices.at(edge.to), edge);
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

void Descent::exchange_rows() {
  std::vector<std::string> to_rank(exchange_.size());
  for (int r = 0; r < exchange_.size(); ++r) {
    MessageWriter w;
    for (Key key : local_.send_keys[r]) w.put_array(rows_[index_.index_of.at(key)].data(), 9);
    to_rank[r] = w.take();
  }
  const std::vector<std::string> received = exchange_.all_to_all(to_rank);
  for (int r = 0; r < exchange_.size(); ++r) {
    MessageReader reader(received[r]);
    for (Key key : local_.receive_keys[r])
      reader.get_array(rows_[index_.index_of.at(key)].data(), 9);
  }
}

void Descent::relax(const std::vector<double>& weights, const std::vector<Key>& fixed_keys) {
  std::vector<int> fixed;
  for (std::size_t v = 0; v < index_.keys.size(); ++v) {
    const Key key = index_.keys[v];
    if (!local_.owns(key) || std::binary_search(fixed_keys.begin(), fixed_keys.end(), key))
      fixed.push_back(static_cast<int>(v));
  }
  if (rows_.empty()) {
    for (Key key : index_.keys) rows_.push_back(local_.graph.vertices.at(key).linear().transpose());
  }
  relax_rotations(weights, fixed);
  relax_translations(weights, fixed);
}

void Descent::relax_rotations(const std::vector<double>& weights, const std::vector<int>& fixed) {
  const Unknowns u = number_unknowns(index_.keys.size(), fixed);
  const auto rotation_cost = [&] {
    double f = 0;
    for (std::size_t e = 0; e < weights.size(); ++e) {
      if (!local_.counted[e]) continue;
      const auto [i, j] = index_.edge_vertices[e];
      f += weights[e] * edge_info_[e].kappa *
           (rows_[j] - measurements_[e].linear().transpose() * rows_[i]).squaredNorm();
    }
    return sum_over_ranks(f, exchange_);
  };
  double previous = rotation_cost();
  for (int k = 0; k < kMaxRelaxationSweeps; ++k) {
    for (int c = 0; c < colours_; ++c) {
      if (colour_[exchange_.rank()] == c && u.count > 0) {
        const std::vector<Pose> poses = local_poses();
        const RelaxationInput in{
            index_.edge_vertices, edge_info_, measurements_, poses, weights, &rows_};
        Eigen::MatrixXd start(3 * u.count, 3);
        for (std::size_t v = 0; v < rows_.size(); ++v) {
          if (u.of_vertex[v] >= 0) start.middleRows<3>(3 * u.of_vertex[v]) = rows_[v];
        }
        const Eigen::MatrixXd x = solve_iterative_system(rotation_system(in, u), start, "rotation");
        for (std::size_t v = 0; v < rows_.size(); ++v) {
          if (u.of_vertex[v] >= 0) rows_[v] = x.middleRows<3>(3 * u.of_vertex[v]);
        }
      }
      if (exchange_.size() > 1) exchange_rows();
    }
    ++sweeps_;
    const double f = rotation_cost();
    if (exchange_.size() == 1 || previous - f <= kRelaxationTolerance * std::max(previous, 1e-300))
      break;
    previous = f;
  }
  for (std::size_t v = 0; v < rows_.size(); ++v) {
    if (u.of_vertex[v] >= 0)
      local_.graph.vertices.at(index_.keys[v]).linear() = project_to_so3(rows_[v].transpose());
  }
  if (exchange_.size() > 1) exchange_boundary(local_, exchange_);
}

void Descent::relax_translations(const std::vector<double>& weights,
                                 const std::vector<int>& fixed) {
  const Unknowns u = number_unknowns(index_.keys.size(), fixed);
  const auto translation_cost = [&] {
    double f = 0;
    for (std::size_t e = 0; e < weights.size(); ++e) {
      if (!local_.counted[e]) continue;
      const PoseGraphEdge& edge = local_.graph.edges[e];
      const Pose& a = local_.graph.vertices.at(edge.from);
      const Pose& b = local_.graph.vertices.at(edge.to);
      f += weights[e] * edge_info_[e].tau *
           (b.translation() - a.translation() - a.linear() * edge.measurement.translation())
               .squaredNorm();
    }
    return sum_over_ranks(f, exchange_);
  };
  double previous = translation_cost();
  for (int k = 0; k < kMaxRelaxationSweeps; ++k) {
    by_colour([&] {
      if (u.count == 0) return;
      const std::vector<Pose> poses = local_poses();
      std::vector<Eigen::Matrix3d> rotations;
      for (const Pose& p : poses) rotations.push_back(p.linear());
      const RelaxationInput in{index_.edge_vertices, edge_info_, measurements_, poses, weights};
      Eigen::MatrixXd start(u.count, 3);
      for (std::size_t v = 0; v < poses.size(); ++v) {
        if (u.of_vertex[v] >= 0) start.row(u.of_vertex[v]) = poses[v].translation().transpose();
      }
      const Eigen::MatrixXd t =
          solve_iterative_system(translation_system(in, u, rotations), start, "translation");
      for (std::size_t v = 0; v < poses.size(); ++v) {
        if (u.of_vertex[v] >= 0)
          local_.graph.vertices.at(index_.keys[v]).translation() =
              t.row(u.of_vertex[v]).transpose();
      }
    });
    const double f = translation_cost();
    if (exchange_.size() == 1 || previous - f <= kRelaxationTolerance * std::max(previous, 1e-300))
      break;
    previous = f;
  }
}

}  // namespace mm::pgo
