// The linear systems of the chordal relaxation (relaxation_systems.h).

#include "relaxation_systems.h"

#include <spdlog/spdlog.h>

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCholesky>

#include "multimesh/data/error.h"

namespace mm::pgo {

Unknowns number_unknowns(std::size_t vertices, const std::vector<int>& anchors) {
  Unknowns u;
  u.of_vertex.assign(vertices, 0);
  for (int a : anchors) u.of_vertex[a] = -1;
  for (int& k : u.of_vertex) k = k < 0 ? -1 : u.count++;
  return u;
}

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
      rhs.middleRows<3>(3 * uj) += w * A * in.fixed_rows(i);
    } else if (ui >= 0 && uj < 0) {
      rhs.middleRows<3>(3 * ui) += w * A.transpose() * in.fixed_rows(j);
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

}  // namespace mm::pgo
