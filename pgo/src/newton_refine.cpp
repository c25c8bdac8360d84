// Riemannian Newton on SE(3)^n for the chordal objective f = sum_e w_e |r_e|^2.
//
// The residual is linear in each pose's 12 ambient numbers x = [vec(R); t] (chordal_residual.cpp),
// so in ambient coordinates f is an exact quadratic with gradient G = 2 J_amb^T r and Hessian
// 2 J_amb^T J_amb. A pose moves by the retraction R <- Exp(omega) R, t <- Exp(omega) t + v; its
// first derivative is the plus Jacobian P, its second derivative along (omega, v) is
// ([omega]x^2 R, [omega]x^2 t). Hence the Hessian in the tangent coordinates is
//   H = 2 P^T J_amb^T J_amb P + W,   W_v(omega) = G_R : ([omega]x^2 R) + g_t . ([omega]x^2 t),
// and with [omega]x^2 = omega omega^T - |omega|^2 I and M = R G_R^T + t g_t^T:
//   W_v = sym(M) - tr(M) I   (a 3x3 block on omega, per pose).

#include "newton_refine.h"

#include <Eigen/CholmodSupport>
#include <Eigen/Sparse>
#include <algorithm>
#include <cmath>

namespace mm::pgo {
namespace {

using Blocks = std::vector<PoseBlock, Eigen::aligned_allocator<PoseBlock>>;

double objective(const Blocks& blocks, const std::vector<RefineEdge>& edges) {
  double f = 0;
  Eigen::Matrix<double, 12, 1> r;
  for (const RefineEdge& e : edges) {
    if (!(e.gnc_weight > 0)) continue;
    chordal_residual_ambient(blocks[e.i].data(), blocks[e.j].data(), e.R_ij, e.t_ij,
                             std::sqrt(e.weights.kappa), std::sqrt(e.weights.tau), r.data(),
                             nullptr, nullptr);
    f += e.gnc_weight * r.squaredNorm();
  }
  return f;
}

}  // namespace

RefineReport newton_refine(Blocks& blocks, const std::vector<RefineEdge>& edges,
                           const std::vector<int>& fixed, int max_iterations,
                           double relative_gradient_tolerance) {
  const int n = static_cast<int>(blocks.size());
  std::vector<int> unknown(n, 0);
  for (int v : fixed) unknown[v] = -1;
  int count = 0;
  for (int v = 0; v < n; ++v) {
    if (unknown[v] == 0) unknown[v] = count++;
  }
  RefineReport report;
  double f = objective(blocks, edges);
  report.cost = f;
  if (count == 0) {
    report.converged = true;
    return report;
  }
  double lambda = 1e-8;
  double first_gradient = -1;
  for (int iteration = 0; iteration < max_iterations; ++iteration) {
    std::vector<Eigen::Triplet<double>> triplets;
    triplets.reserve(edges.size() * 4 * 36 + n * 9);
    Eigen::VectorXd g = Eigen::VectorXd::Zero(6 * count);
    std::vector<Eigen::Matrix<double, 12, 1>> ambient_gradient(
        n, Eigen::Matrix<double, 12, 1>::Zero());
    Eigen::Matrix<double, 12, 1> r;
    AmbientJacobian A_i, A_j;
    PlusJacobian P_i, P_j;
    for (const RefineEdge& e : edges) {
      if (!(e.gnc_weight > 0)) continue;
      chordal_residual_ambient(blocks[e.i].data(), blocks[e.j].data(), e.R_ij, e.t_ij,
                               std::sqrt(e.weights.kappa), std::sqrt(e.weights.tau), r.data(),
                               A_i.data(), A_j.data());
      const double w2 = 2 * e.gnc_weight;
      ambient_gradient[e.i] += w2 * A_i.transpose() * r;
      ambient_gradient[e.j] += w2 * A_j.transpose() * r;
      pose_block_plus_jacobian(blocks[e.i].data(), P_i.data());
      pose_block_plus_jacobian(blocks[e.j].data(), P_j.data());
      const Eigen::Matrix<double, 12, 6> J[2] = {A_i * P_i, A_j * P_j};
      const int u[2] = {unknown[e.i], unknown[e.j]};
      for (int a = 0; a < 2; ++a) {
        if (u[a] < 0) continue;
        g.segment<6>(6 * u[a]) += w2 * J[a].transpose() * r;
        for (int b = 0; b < 2; ++b) {
          if (u[b] < 0) continue;
          const Eigen::Matrix<double, 6, 6> block = w2 * J[a].transpose() * J[b];
          for (int p = 0; p < 6; ++p) {
            for (int q = 0; q < 6; ++q)
              triplets.emplace_back(6 * u[a] + p, 6 * u[b] + q, block(p, q));
          }
        }
      }
    }
    for (int v = 0; v < n; ++v) {
      if (unknown[v] < 0) continue;
      const Eigen::Map<const Eigen::Matrix3d> R(blocks[v].data());
      const Eigen::Map<const Eigen::Vector3d> t(blocks[v].data() + 9);
      const Eigen::Map<const Eigen::Matrix3d> G_R(ambient_gradient[v].data());
      const Eigen::Vector3d g_t = ambient_gradient[v].tail<3>();
      const Eigen::Matrix3d M = R * G_R.transpose() + t * g_t.transpose();
      const Eigen::Matrix3d W = 0.5 * (M + M.transpose()) - M.trace() * Eigen::Matrix3d::Identity();
      for (int p = 0; p < 3; ++p) {
        for (int q = 0; q < 3; ++q)
          triplets.emplace_back(6 * unknown[v] + p, 6 * unknown[v] + q, W(p, q));
      }
    }
    const double gradient_norm = g.norm();
    if (first_gradient < 0) first_gradient = gradient_norm;
    if (gradient_norm <= relative_gradient_tolerance * std::max(first_gradient, 1e-300)) {
      report.converged = true;
      break;
    }
    Eigen::SparseMatrix<double> H(6 * count, 6 * count);
    H.setFromTriplets(triplets.begin(), triplets.end());
    const Eigen::VectorXd diagonal = H.diagonal().cwiseAbs().cwiseMax(1e-12);
    Eigen::CholmodSupernodalLLT<Eigen::SparseMatrix<double>> solver;
    // An indefinite Hessian far from the optimum is expected and handled (more damping below);
    // CHOLMOD would print a warning for each such attempt.
    solver.cholmod().print = 0;
    solver.analyzePattern(H);
    bool accepted = false;
    for (int attempt = 0; attempt < 12 && !accepted; ++attempt) {
      Eigen::SparseMatrix<double> damped = H;
      for (int k = 0; k < damped.rows(); ++k) damped.coeffRef(k, k) += lambda * diagonal(k);
      solver.factorize(damped);
      if (solver.info() != Eigen::Success) {
        lambda *= 10;  // indefinite far from the optimum: damp more
        continue;
      }
      const Eigen::VectorXd delta = solver.solve(-g);
      // Predicted decrease of the (damped) quadratic model: when it is at rounding level the
      // estimate is at the optimum and no step can measurably improve it.
      if (-0.5 * g.dot(delta) <= 1e-13 * f) {
        report.converged = true;
        break;
      }
      Blocks trial = blocks;
      for (int v = 0; v < n; ++v) {
        if (unknown[v] < 0) continue;
        pose_block_plus(blocks[v].data(), delta.data() + 6 * unknown[v], trial[v].data());
      }
      const double f_trial = objective(trial, edges);
      if (std::isfinite(f_trial) && f_trial <= f) {
        accepted = true;
        // Copied element by element: the Ceres problem points into `blocks`' storage.
        std::copy(trial.begin(), trial.end(), blocks.begin());
        if (f - f_trial <= 1e-15 * f) report.converged = true;  // at the optimum to rounding
        f = f_trial;
        lambda = std::max(lambda / 10, 1e-12);
      } else {
        lambda *= 10;
      }
    }
    report.iterations = iteration + 1;
    if (!accepted || report.converged) break;
  }
  report.cost = f;
  return report;
}

}  // namespace mm::pgo
