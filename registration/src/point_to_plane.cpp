#include "point_to_plane.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace mm::registration::detail {
namespace {

/// Robust scale of the residuals: 1.4826 times their median absolute value (a Gaussian's sigma).
/// `scratch` holds the absolute values.
double residual_scale(const std::vector<Pair>& pairs, std::vector<double>& scratch) {
  scratch.resize(pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) scratch[k] = std::abs(pairs[k].r);
  std::nth_element(scratch.begin(), scratch.begin() + scratch.size() / 2, scratch.end());
  return 1.4826 * scratch[scratch.size() / 2];
}

/// Tukey's biweight at `c` scales: residuals beyond it (other surfaces, occlusion edges, the
/// noise's far tails) get no weight, and the weights fall smoothly so the pairing can change
/// between iterations without a jump in the cost.
double tukey_weight(double r, double c) {
  if (std::abs(r) >= c) return 0.0;
  const double x = 1.0 - (r / c) * (r / c);
  return x * x;
}

/// The left perturbation that takes `from` to `to`: (omega, v) with to = exp(omega, v) from, to
/// first order in v (the prior needs no more: its poses are millimetres apart).
Eigen::Matrix<double, 6, 1> left_difference(const Pose& to, const Pose& from) {
  const Pose D = to * from.inverse();
  const Eigen::AngleAxisd aa(D.linear());
  Eigen::Matrix<double, 6, 1> delta;
  delta << aa.angle() * aa.axis(), D.translation();
  return delta;
}

/// J^T W J without the part the target normals' noise adds. A measured normal is n + e, with e
/// across n of variance s^2 / 2 on each of the two axes (s^2 = E|e|^2), so the Jacobian
/// J = A n, A = [[q]x; I], gains A e and E[J J^T] = J0 J0^T + A E[e e^T] A^T, where
/// E[e e^T] = s^2 / 2 (I - n n^T). Summed over the pairs, sum w A (I - n n^T) A^T =
/// M - J^T W J with M = sum w A A^T = [[sum w (|q|^2 I - q q^T), sum w [q]x]; [sum w [q]x^T,
/// sum w I]]. Two paired normals disagree by the noise of both: E|n - n_source|^2 = 2 s^2.
Eigen::Matrix<double, 6, 6> denoised_hessian(const NormalEquations& eq) {
  if (eq.weight_sum <= 0) return eq.JtJ;
  const double s2 = eq.normal_disagreement / (2.0 * eq.weight_sum);
  const Eigen::Vector3d& q = eq.q_sum;
  Eigen::Matrix3d q_cross;
  q_cross << 0, -q.z(), q.y(), q.z(), 0, -q.x(), -q.y(), q.x(), 0;
  Eigen::Matrix<double, 6, 6> M;
  M.topLeftCorner<3, 3>() = eq.qqT_sum.trace() * Eigen::Matrix3d::Identity() - eq.qqT_sum;
  M.topRightCorner<3, 3>() = q_cross;
  M.bottomLeftCorner<3, 3>() = q_cross.transpose();
  M.bottomRightCorner<3, 3>() = eq.weight_sum * Eigen::Matrix3d::Identity();
  const Eigen::Matrix<double, 6, 6> H = eq.JtJ - 0.5 * s2 * (M - eq.JtJ);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> solver(H);
  const double floor = 1e-12 * std::max(solver.eigenvalues()[5], 0.0);
  const Eigen::Matrix<double, 6, 1> clamped = solver.eigenvalues().cwiseMax(floor);
  return solver.eigenvectors() * clamped.asDiagonal() * solver.eigenvectors().transpose();
}

double pair_variance(const NormalEquations& eq, double residual_correlation) {
  return std::max(eq.squared_residuals / double(eq.pairs), 1e-12) * residual_correlation;
}

}  // namespace

/// With q(xi) = q + omega x q + v: dr/domega = (q x n)^T, dr/dv = n^T.
NormalEquations linearise(const std::vector<Pair>& pairs, double tukey_scales,
                          std::vector<double>& scratch) {
  NormalEquations eq;
  if (pairs.empty()) return eq;
  const double c = tukey_scales * std::max(residual_scale(pairs, scratch), 1e-6);
  for (const Pair& pair : pairs) {
    const double w = tukey_weight(pair.r, c);
    if (w == 0) continue;
    Eigen::Matrix<double, 6, 1> J;
    J << pair.q.cross(pair.n), pair.n;
    eq.JtJ.selfadjointView<Eigen::Upper>().rankUpdate(J, w);
    eq.Jtr += w * J * pair.r;
    eq.squared_residuals += pair.r * pair.r;
    eq.lever_sum += pair.lever;
    eq.weight_sum += w;
    eq.normal_disagreement += w * (pair.n - pair.source_n).squaredNorm();
    eq.q_sum += w * pair.q;
    eq.qqT_sum += w * pair.q * pair.q.transpose();
    ++eq.pairs;
  }
  eq.JtJ = eq.JtJ.selfadjointView<Eigen::Upper>();
  return eq;
}

double conditioning(const NormalEquations& eq) {
  const double length = eq.lever_sum / double(eq.pairs);
  Eigen::Matrix<double, 6, 1> scale;
  scale << Eigen::Vector3d::Constant(1.0 / length), Eigen::Vector3d::Ones();
  const Eigen::Matrix<double, 6, 6> normalised =
      scale.asDiagonal() * eq.JtJ * scale.asDiagonal() / double(eq.pairs);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> solver(normalised,
                                                                    Eigen::EigenvaluesOnly);
  return solver.eigenvalues()[0];
}

/// The pairs' residuals, each of variance (mean squared residual) x residual_correlation, and a
/// Gaussian prior on the starting pose. The prior holds the directions the surfaces constrain
/// weakly (a corridor's length) at the start instead of letting small systematic residuals slide
/// them.
Eigen::Matrix<double, 6, 1> gauss_newton_step(const NormalEquations& eq, const Pose& T,
                                              const Pose& T_start, const SolveSettings& s) {
  if (s.prior_translation_sigma <= 0 || s.prior_rotation_sigma <= 0) {
    Eigen::Matrix<double, 6, 6> A = eq.JtJ;
    A.diagonal().array() += 1e-6 * eq.JtJ.trace();
    return A.ldlt().solve(-eq.Jtr);
  }
  const double variance = pair_variance(eq, s.residual_correlation);
  const Eigen::Matrix<double, 6, 6> prior = prior_information(s);
  const Eigen::Matrix<double, 6, 6> A = eq.JtJ / variance + prior;
  const Eigen::Matrix<double, 6, 1> b = eq.Jtr / variance + prior * left_difference(T, T_start);
  return A.ldlt().solve(-b);
}

Eigen::Matrix<double, 6, 6> pairs_information(const NormalEquations& eq,
                                              double residual_correlation) {
  return denoised_hessian(eq) / pair_variance(eq, residual_correlation);
}

Eigen::Matrix<double, 6, 6> prior_information(const SolveSettings& s) {
  Eigen::Matrix<double, 6, 6> prior = Eigen::Matrix<double, 6, 6>::Zero();
  if (s.prior_translation_sigma <= 0 || s.prior_rotation_sigma <= 0) return prior;
  prior.diagonal() << Eigen::Vector3d::Constant(1.0 /
                                                (s.prior_rotation_sigma * s.prior_rotation_sigma)),
      Eigen::Vector3d::Constant(1.0 / (s.prior_translation_sigma * s.prior_translation_sigma));
  return prior;
}

/// A right update (rho, phi) in the source frame is the same motion as the left update (omega, v)
/// when omega = R phi and v = R rho + t x (R phi), so the information over (rho, phi) is
/// A^T I A with that linear map A.
Eigen::Matrix<double, 6, 6> as_edge_information(const Eigen::Matrix<double, 6, 6>& left,
                                                const Pose& T) {
  const Eigen::Matrix3d R = T.linear();
  const Eigen::Vector3d t = T.translation();
  Eigen::Matrix3d t_cross;
  t_cross << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
  A.block<3, 3>(0, 3) = R;            // omega from phi
  A.block<3, 3>(3, 0) = R;            // v from rho
  A.block<3, 3>(3, 3) = t_cross * R;  // v from phi
  return A.transpose() * left * A;
}

Pose exp_se3_left(const Eigen::Matrix<double, 6, 1>& xi) {
  Pose step = Pose::Identity();
  const Eigen::Vector3d omega = xi.head<3>();
  const double angle = omega.norm();
  if (angle > 0) step.linear() = Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix();
  step.translation() = xi.tail<3>();
  return step;
}

}  // namespace mm::registration::detail
