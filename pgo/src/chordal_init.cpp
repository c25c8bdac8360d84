// Chordal initialisation: the rotation-averaging relaxation that lets a local solver reach the
// global optimum of the seed's cost (section 3.1 (2)) on the SE-Sync benchmarks.

#include "multimesh/pgo/chordal_init.h"

#include <spdlog/spdlog.h>

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCholesky>
#include <deque>

#include "chordal_relaxation.h"
#include "graph_checks.h"
#include "multimesh/data/error.h"
#include "multimesh/data/pose.h"

namespace mm::pgo {
namespace {

// Unknown numbering: anchors keep their input poses, the other vertices are numbered.
struct Unknowns {
  std::vector<int> of_vertex;  // -1 for an anchor
  int count = 0;
};

Unknowns number_unknowns(std::size_t vertices, const std::vector<int>& anchors) {
  Unknowns u;
  u.of_vertex.assign(vertices, 0);
  for (int a : anchors) u.of_vertex[a] = -1;
  for (int& k : u.of_vertex) k = k < 0 ? -1 : u.count++;
  return u;
}

// The first vertex of each connected component over the edges with weight > 0.
std::vector<int> component_anchors(const GraphIndex& index, const std::vector<double>& weights) {
  int components = 0;
  const std::vector<int> component = connected_components(index, weights, &components);
  std::vector<int> anchors;
  for (std::size_t v = 0; v < component.size(); ++v) {
    if (component[v] == static_cast<int>(anchors.size())) anchors.push_back(static_cast<int>(v));
  }
  return anchors;
}

// A symmetric positive definite system H x = rhs with several right-hand sides.
struct LinearSystem {
  Eigen::SparseMatrix<double> H;
  Eigen::MatrixXd rhs;
};

struct RelaxationInput {
  const std::vector<std::pair<int, int>>& edge_vertices;
  const std::vector<EdgeWeights>& weights;
  const std::vector<Pose>& measurements;
  const std::vector<Pose>& input;
  const std::vector<double>& edge_weights;  // empty: all ones
  double weight(std::size_t e) const { return edge_weights.empty() ? 1.0 : edge_weights[e]; }
};

// Rotations: sum_e kappa_e w_e |R_j - R_i R_ij|_F^2 with R unconstrained. Row k of R_j = R_i R_ij
// reads x_j = R_ij^T x_i with x the row as a column: one system in 3 unknowns per vertex, shared
// by the three rows (three right-hand sides; column k of the solution holds row k of R).
LinearSystem rotation_system(const RelaxationInput& in, const Unknowns& u) {
  std::vector<Eigen::Triplet<double>> triplets;
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(3 * u.count, 3);
  auto add_block = [&](int a, int b, const Eigen::Matrix3d& block) {
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        if (block(r, c) != 0) triplets.emplace_back(3 * a + r, 3 * b + c, block(r, c));
      }
    }
  };
  for (std::size_t e = 0; e < in.edge_vertices.size(); ++e) {
    const double w = in.weights[e].kappa * in.weight(e);
    if (!(w > 0)) continue;
    const auto [i, j] = in.edge_vertices[e];
    const Eigen::Matrix3d A = in.measurements[e].linear().transpose();
    const int ui = u.of_vertex[i], uj = u.of_vertex[j];
    const Eigen::Matrix3d wI = w * Eigen::Matrix3d::Identity();
    if (ui >= 0) add_block(ui, ui, wI);  // A^T A = I
    if (uj >= 0) add_block(uj, uj, wI);
    if (ui >= 0 && uj >= 0) {
      add_block(ui, uj, -w * A.transpose());
      add_block(uj, ui, -w * A);
    } else if (ui < 0 && uj >= 0) {
      rhs.middleRows<3>(3 * uj) += w * A * in.input[i].linear().transpose();
    } else if (ui >= 0 && uj < 0) {
      rhs.middleRows<3>(3 * ui) += w * A.transpose() * in.input[j].linear().transpose();
    }
  }
  LinearSystem s{Eigen::SparseMatrix<double>(3 * u.count, 3 * u.count), rhs};
  s.H.setFromTriplets(triplets.begin(), triplets.end());
  return s;
}

// Translations given the rotations: sum_e tau_e w_e |t_j - t_i - R_i t_ij|^2, a weighted graph
// Laplacian system (three right-hand sides, one per coordinate).
LinearSystem translation_system(const RelaxationInput& in, const Unknowns& u,
                                const std::vector<Eigen::Matrix3d>& rotations) {
  std::vector<Eigen::Triplet<double>> triplets;
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(u.count, 3);
  for (std::size_t e = 0; e < in.edge_vertices.size(); ++e) {
    const double w = in.weights[e].tau * in.weight(e);
    if (!(w > 0)) continue;
    const auto [i, j] = in.edge_vertices[e];
    const Eigen::RowVector3d c = (rotations[i] * in.measurements[e].translation()).transpose();
    const int ui = u.of_vertex[i], uj = u.of_vertex[j];
    if (ui >= 0) {
      triplets.emplace_back(ui, ui, w);
      rhs.row(ui) -= w * c;
    }
    if (uj >= 0) {
      triplets.emplace_back(uj, uj, w);
      rhs.row(uj) += w * c;
    }
    if (ui >= 0 && uj >= 0) {
      triplets.emplace_back(ui, uj, -w);
      triplets.emplace_back(uj, ui, -w);
    } else if (ui < 0 && uj >= 0) {
      rhs.row(uj) += w * in.input[i].translation().transpose();
    } else if (ui >= 0 && uj < 0) {
      rhs.row(ui) += w * in.input[j].translation().transpose();
    }
  }
  LinearSystem s{Eigen::SparseMatrix<double>(u.count, u.count), rhs};
  s.H.setFromTriplets(triplets.begin(), triplets.end());
  return s;
}

Eigen::MatrixXd solve_direct_system(const LinearSystem& s, const char* what) {
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(s.H);
  if (solver.info() != Eigen::Success) {
    throw InputError(std::string("chordal initialisation: the ") + what +
                     " system is singular (degenerate graph)");
  }
  Eigen::MatrixXd x = solver.solve(s.rhs);
  if (!x.allFinite()) throw InputError(std::string("chordal initialisation: ") + what + " failed");
  return x;
}

// The proximal term of ChordalRelaxation::solve_iterative, then CG from the previous solution.
Eigen::MatrixXd solve_iterative_system(LinearSystem s, const Eigen::MatrixXd& previous,
                                       const char* what) {
  const double eps = 1e-10 * s.H.diagonal().mean();
  for (int k = 0; k < s.H.rows(); ++k) s.H.coeffRef(k, k) += eps;
  s.rhs += eps * previous;
  Eigen::ConjugateGradient<Eigen::SparseMatrix<double>, Eigen::Lower | Eigen::Upper> cg(s.H);
  // Relative residual 1e-10: the solution then agrees with the direct one to about 1e-10
  // (measured on sphere2500 and torus3D with 1% and 50% outliers).
  cg.setTolerance(1e-10);
  Eigen::MatrixXd x = cg.solveWithGuess(s.rhs, previous);
  if (cg.info() == Eigen::Success && x.allFinite()) return x;
  spdlog::debug("chordal relaxation: CG did not converge on the {} system; solving directly", what);
  return solve_direct_system(s, what);
}

std::vector<Eigen::Matrix3d> rotations_from_rows(const Eigen::MatrixXd& x, const Unknowns& u,
                                                 const std::vector<Pose>& input) {
  std::vector<Eigen::Matrix3d> rotations(input.size());
  for (std::size_t v = 0; v < input.size(); ++v) {
    const int k = u.of_vertex[v];
    rotations[v] = k >= 0 ? project_to_so3(x.middleRows<3>(3 * k).transpose())
                          : Eigen::Matrix3d(input[v].linear());
  }
  return rotations;
}

std::vector<Pose> assemble_poses(const std::vector<Eigen::Matrix3d>& rotations,
                                 const Eigen::MatrixXd& translations, const Unknowns& u,
                                 const std::vector<Pose>& input) {
  std::vector<Pose> out(input.size(), Pose::Identity());
  for (std::size_t v = 0; v < input.size(); ++v) {
    const int k = u.of_vertex[v];
    out[v].linear() = rotations[v];
    out[v].translation() =
        k >= 0 ? Eigen::Vector3d(translations.row(k).transpose()) : input[v].translation();
  }
  return out;
}

}  // namespace

ChordalRelaxation::ChordalRelaxation(const PoseGraph& graph, const GraphIndex& index,
                                     const std::vector<EdgeWeights>& weights)
    : edge_vertices_(index.edge_vertices), weights_(weights) {
  measurements_.reserve(graph.edges.size());
  for (const PoseGraphEdge& edge : graph.edges) measurements_.push_back(edge.measurement);
  input_.reserve(index.keys.size());
  for (Key key : index.keys) {
    input_.push_back(graph.vertices.at(key));
    previous_rotations_.push_back(input_.back().linear().transpose());
    previous_translations_.push_back(input_.back().translation());
  }
}

std::vector<Pose> ChordalRelaxation::solve_direct(const std::vector<double>& edge_weights) const {
  GraphIndex index;
  index.keys.resize(input_.size());
  index.edge_vertices = edge_vertices_;
  const Unknowns u = number_unknowns(input_.size(), component_anchors(index, edge_weights));
  const RelaxationInput in{edge_vertices_, weights_, measurements_, input_, edge_weights};
  Eigen::MatrixXd x;
  if (u.count > 0) x = solve_direct_system(rotation_system(in, u), "rotation");
  const std::vector<Eigen::Matrix3d> rotations = rotations_from_rows(x, u, input_);
  Eigen::MatrixXd t;
  if (u.count > 0) t = solve_direct_system(translation_system(in, u, rotations), "translation");
  return assemble_poses(rotations, t, u, input_);
}

std::vector<Pose> ChordalRelaxation::solve_iterative(const std::vector<double>& edge_weights,
                                                     const std::vector<int>& anchors) {
  const Unknowns u = number_unknowns(input_.size(), anchors);
  if (u.count == 0) return input_;
  const RelaxationInput in{edge_vertices_, weights_, measurements_, input_, edge_weights};
  Eigen::MatrixXd x_previous(3 * u.count, 3), t_previous(u.count, 3);
  for (std::size_t v = 0; v < input_.size(); ++v) {
    const int k = u.of_vertex[v];
    if (k < 0) continue;
    x_previous.middleRows<3>(3 * k) = previous_rotations_[v];
    t_previous.row(k) = previous_translations_[v].transpose();
  }
  const Eigen::MatrixXd x = solve_iterative_system(rotation_system(in, u), x_previous, "rotation");
  const std::vector<Eigen::Matrix3d> rotations = rotations_from_rows(x, u, input_);
  const Eigen::MatrixXd t =
      solve_iterative_system(translation_system(in, u, rotations), t_previous, "translation");
  for (std::size_t v = 0; v < input_.size(); ++v) {
    const int k = u.of_vertex[v];
    if (k < 0) continue;
    previous_rotations_[v] = x.middleRows<3>(3 * k);
    previous_translations_[v] = t.row(k).transpose();
  }
  return assemble_poses(rotations, t, u, input_);
}

std::map<Key, Pose> chordal_initialization(const PoseGraph& graph,
                                           const std::vector<double>& edge_weights) {
  const GraphIndex index = index_and_check(graph);
  const ChordalRelaxation relaxation(graph, index, all_edge_weights(graph));
  const std::vector<Pose> poses = relaxation.solve_direct(edge_weights);
  std::map<Key, Pose> out;
  for (std::size_t v = 0; v < poses.size(); ++v)
    out.emplace_hint(out.end(), index.keys[v], poses[v]);
  return out;
}

std::map<Key, Pose> odometry_initialization(const PoseGraph& graph) {
  const GraphIndex index = index_and_check(graph);
  const int n = static_cast<int>(index.keys.size());
  // Adjacency over odometry edges only, in both directions.
  std::vector<std::vector<std::pair<int, Pose>>> next(n);
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    if (graph.edges[e].kind != EdgeKind::kOdometry) continue;
    const auto [i, j] = index.edge_vertices[e];
    next[i].emplace_back(j, graph.edges[e].measurement);
    next[j].emplace_back(i, graph.edges[e].measurement.inverse());
  }
  std::vector<Pose> pose(n);
  std::vector<bool> reached(n, false);
  for (int root = 0; root < n; ++root) {
    if (reached[root]) continue;
    pose[root] = graph.vertices.at(index.keys[root]);
    reached[root] = true;
    std::deque<int> queue{root};
    while (!queue.empty()) {
      const int v = queue.front();
      queue.pop_front();
      for (const auto& [w, relative] : next[v]) {
        if (reached[w]) continue;
        reached[w] = true;
        pose[w] = pose[v] * relative;
        queue.push_back(w);
      }
    }
  }
  std::map<Key, Pose> out;
  for (int v = 0; v < n; ++v) out.emplace_hint(out.end(), index.keys[v], pose[v]);
  return out;
}

}  // namespace mm::pgo
