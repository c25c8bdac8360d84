// Chordal initialisation: the rotation-averaging relaxation that lets a local solver reach the
// global optimum of the seed's cost (section 3.1 (2)) on the SE-Sync benchmarks.

#include "multimesh/pgo/chordal_init.h"

#include <spdlog/spdlog.h>

#include <Eigen/SVD>
#include <Eigen/SparseCholesky>
#include <deque>

#include "graph_checks.h"
#include "multimesh/data/error.h"

namespace mm::pgo {
namespace {

Eigen::Matrix3d project_to_so3(const Eigen::Matrix3d& m) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(m, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1 : 1;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

// Unknown numbering: anchors (first vertex of each component) are fixed, the others numbered.
struct Unknowns {
  std::vector<int> of_vertex;  // -1 for an anchor
  int count = 0;
};

Unknowns number_unknowns(const std::vector<int>& component) {
  Unknowns u;
  u.of_vertex.assign(component.size(), -1);
  std::vector<bool> seen;
  for (std::size_t v = 0; v < component.size(); ++v) {
    const int c = component[v];
    if (c >= static_cast<int>(seen.size())) seen.resize(c + 1, false);
    if (!seen[c]) {
      seen[c] = true;  // the first vertex of a component is its anchor
      continue;
    }
    u.of_vertex[v] = u.count++;
  }
  return u;
}

template <typename Matrix>
Matrix solve_spd(const Eigen::SparseMatrix<double>& H, const Matrix& rhs, const char* what) {
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver(H);
  if (solver.info() != Eigen::Success) {
    throw InputError(std::string("chordal initialisation: the ") + what +
                     " system is singular (degenerate graph)");
  }
  Matrix x = solver.solve(rhs);
  if (!x.allFinite()) throw InputError(std::string("chordal initialisation: ") + what + " failed");
  return x;
}

}  // namespace

std::map<Key, Pose> chordal_initialization(const PoseGraph& graph,
                                           const std::vector<double>& edge_weights) {
  const GraphIndex index = index_and_check(graph);
  const std::vector<EdgeWeights> weights = all_edge_weights(graph);
  int components = 0;
  const std::vector<int> component = connected_components(index, edge_weights, &components);
  const Unknowns u = number_unknowns(component);
  const int n = static_cast<int>(index.keys.size());
  std::vector<Pose> input(n);
  for (int v = 0; v < n; ++v) input[v] = graph.vertices.at(index.keys[v]);
  auto used = [&](std::size_t e) { return edge_weights.empty() || edge_weights[e] > 0; };
  auto weight = [&](std::size_t e) { return edge_weights.empty() ? 1.0 : edge_weights[e]; };

  // Rotations. Row k of R_j = row k of R_i R_ij, i.e. x_j = R_ij^T x_i with x the row as a column:
  // one linear system in 3 unknowns per vertex, shared by the three rows (three right-hand sides).
  std::vector<Eigen::Triplet<double>> triplets;
  Eigen::MatrixXd rhs = Eigen::MatrixXd::Zero(3 * u.count, 3);
  auto add_block = [&](int a, int b, const Eigen::Matrix3d& block) {
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        if (block(r, c) != 0) triplets.emplace_back(3 * a + r, 3 * b + c, block(r, c));
      }
    }
  };
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    if (!used(e)) continue;
    const auto [i, j] = index.edge_vertices[e];
    const double w = weights[e].kappa * weight(e);
    const Eigen::Matrix3d A = graph.edges[e].measurement.linear().transpose();
    const int ui = u.of_vertex[i], uj = u.of_vertex[j];
    const Eigen::Matrix3d wI = w * Eigen::Matrix3d::Identity();
    if (ui >= 0) add_block(ui, ui, wI);  // A^T A = I
    if (uj >= 0) add_block(uj, uj, wI);
    if (ui >= 0 && uj >= 0) {
      add_block(ui, uj, -w * A.transpose());
      add_block(uj, ui, -w * A);
    } else if (ui < 0 && uj >= 0) {
      rhs.middleRows<3>(3 * uj) += w * A * input[i].linear().transpose();
    } else if (ui >= 0 && uj < 0) {
      rhs.middleRows<3>(3 * ui) += w * A.transpose() * input[j].linear().transpose();
    }
  }
  std::vector<Eigen::Matrix3d> rotations(n);
  if (u.count > 0) {
    Eigen::SparseMatrix<double> H(3 * u.count, 3 * u.count);
    H.setFromTriplets(triplets.begin(), triplets.end());
    const Eigen::MatrixXd x = solve_spd(H, rhs, "rotation");
    for (int v = 0; v < n; ++v) {
      // Column k of x holds row k of R, so R = x_block^T.
      if (u.of_vertex[v] >= 0) {
        rotations[v] = project_to_so3(x.middleRows<3>(3 * u.of_vertex[v]).transpose());
      }
    }
  }
  for (int v = 0; v < n; ++v) {
    if (u.of_vertex[v] < 0) rotations[v] = input[v].linear();
  }

  // Translations given the rotations: t_j - t_i = R_i t_ij, a weighted graph Laplacian system.
  triplets.clear();
  Eigen::MatrixXd rhs_t = Eigen::MatrixXd::Zero(u.count, 3);
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    if (!used(e)) continue;
    const auto [i, j] = index.edge_vertices[e];
    const double w = weights[e].tau * weight(e);
    const Eigen::RowVector3d c =
        (rotations[i] * graph.edges[e].measurement.translation()).transpose();
    const int ui = u.of_vertex[i], uj = u.of_vertex[j];
    if (ui >= 0) {
      triplets.emplace_back(ui, ui, w);
      rhs_t.row(ui) -= w * c;
    }
    if (uj >= 0) {
      triplets.emplace_back(uj, uj, w);
      rhs_t.row(uj) += w * c;
    }
    if (ui >= 0 && uj >= 0) {
      triplets.emplace_back(ui, uj, -w);
      triplets.emplace_back(uj, ui, -w);
    } else if (ui < 0 && uj >= 0) {
      rhs_t.row(uj) += w * input[i].translation().transpose();
    } else if (ui >= 0 && uj < 0) {
      rhs_t.row(ui) += w * input[j].translation().transpose();
    }
  }
  Eigen::MatrixXd translations;
  if (u.count > 0) {
    Eigen::SparseMatrix<double> H(u.count, u.count);
    H.setFromTriplets(triplets.begin(), triplets.end());
    translations = solve_spd(H, rhs_t, "translation");
  }

  std::map<Key, Pose> out;
  for (int v = 0; v < n; ++v) {
    Pose pose = Pose::Identity();
    pose.linear() = rotations[v];
    pose.translation() = u.of_vertex[v] >= 0 ? Eigen::Vector3d(translations.row(u.of_vertex[v]))
                                             : input[v].translation();
    out.emplace_hint(out.end(), index.keys[v], pose);
  }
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
