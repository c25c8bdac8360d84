// The chordal residual of the seed (section 3.1 (2)):
//   r^2 = w_R |R_j - R_i R_ij|_F^2 + w_t |t_j - t_i - R_i t_ij|^2,
// written as one 12-vector r = [sqrt(kappa) vec(R_j - R_i R_ij); sqrt(tau) (t_j - t_i - R_i t_ij)].
//
// Each pose is stored as x = [vec(R); t] (12 numbers). The residual is linear in those numbers:
//   vec(R_i R_ij) = (R_ij^T kron I3) vec(R_i)   and   R_i t_ij = (t_ij^T kron I3) vec(R_i),
// so its ambient Jacobians are constant per edge:
//   d r / d x_i = [-sqrt(kappa) (R_ij^T kron I3), 0; -sqrt(tau) (t_ij^T kron I3), -sqrt(tau) I3]
//   d r / d x_j = [ sqrt(kappa) I9, 0; 0, sqrt(tau) I3].
// The solver moves a pose by a rigid motion applied on the left, T <- Exp(omega, v) T:
//   R <- Exp(omega) R,  t <- Exp(omega) t + v.
// The chain rule with the plus Jacobian (d vec(R) / d omega_k = vec([e_k]x R), d t / d omega =
// -[t]x, d t / d v = I) gives the tangent Jacobians. Why on the left: the same motion applied to a
// whole region of the graph leaves every edge inside it exactly unchanged, to all orders, so the
// Gauss-Newton model is exact for the graph's slow modes (regions turning and shifting nearly
// rigidly). With R <- R Exp(omega), t <- t + v it is not: on sphere2500 and torus3D
// Levenberg-Marquardt then crawled linearly (step ratio near 2, 40-200 iterations).

#include "multimesh/pgo/chordal_residual.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <cmath>

#include "graph_checks.h"
#include "multimesh/data/error.h"
#include "multimesh/data/pose.h"
#include "pose_block.h"

namespace mm::pgo {
namespace {

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// Exp of so(3) by Rodrigues' formula, with the series near zero.
Eigen::Matrix3d exp_so3(const Eigen::Vector3d& w) {
  const double theta = w.norm();
  if (theta < 1e-10) return Eigen::Matrix3d::Identity() + skew(w);
  return Eigen::AngleAxisd(theta, w / theta).toRotationMatrix();
}

// Named maps: a statement starting `Eigen::Map<...>(ptr) = ...` would declare a variable.
Eigen::Map<Eigen::Matrix3d> mat3(double* p) { return Eigen::Map<Eigen::Matrix3d>(p); }
Eigen::Map<Eigen::Vector3d> vec3(double* p) { return Eigen::Map<Eigen::Vector3d>(p); }

}  // namespace

PoseBlock pose_to_block(const Pose& pose) {
  PoseBlock x;
  Eigen::Map<Eigen::Matrix3d>(x.data()) = pose.linear();
  x.tail<3>() = pose.translation();
  return x;
}

Pose block_to_pose(const double* block) {
  Pose pose = Pose::Identity();
  pose.linear() = project_to_so3(Eigen::Map<const Eigen::Matrix3d>(block));
  pose.translation() = Eigen::Map<const Eigen::Vector3d>(block + 9);
  return pose;
}

void pose_block_plus(const double* x, const double* delta, double* x_plus) {
  const Eigen::Map<const Eigen::Matrix3d> R(x);
  const Eigen::Matrix3d E = exp_so3(Eigen::Map<const Eigen::Vector3d>(delta));
  mat3(x_plus) = E * R;
  vec3(x_plus + 9) =
      E * Eigen::Map<const Eigen::Vector3d>(x + 9) + Eigen::Map<const Eigen::Vector3d>(delta + 3);
}

void pose_block_plus_jacobian(const double* x, double* jacobian) {
  const Eigen::Map<const Eigen::Matrix3d> R(x);
  const Eigen::Map<const Eigen::Vector3d> t(x + 9);
  Eigen::Map<PlusJacobian> J(jacobian);
  J.setZero();
  for (int k = 0; k < 3; ++k) {
    const Eigen::Matrix3d column = skew(Eigen::Vector3d::Unit(k)) * R;
    J.block<9, 1>(0, k) = Eigen::Map<const Eigen::Matrix<double, 9, 1>>(column.data());
  }
  J.block<3, 3>(9, 0) = -skew(t);
  J.block<3, 3>(9, 3).setIdentity();
}

void pose_block_minus(const double* y, const double* x, double* delta) {
  const Eigen::Map<const Eigen::Matrix3d> Rx(x);
  const Eigen::Map<const Eigen::Matrix3d> Ry(y);
  const Eigen::AngleAxisd relative(project_to_so3(Ry * Rx.transpose()));
  const Eigen::Vector3d omega = relative.angle() * relative.axis();
  vec3(delta) = omega;
  vec3(delta + 3) = Eigen::Map<const Eigen::Vector3d>(y + 9) -
                    exp_so3(omega) * Eigen::Map<const Eigen::Vector3d>(x + 9);
}

void pose_block_minus_jacobian(const double* x, double* jacobian) {
  PlusJacobian plus;
  pose_block_plus_jacobian(x, plus.data());
  const Eigen::Map<const Eigen::Vector3d> t(x + 9);
  Eigen::Map<Eigen::Matrix<double, 6, 12, Eigen::RowMajor>> J(jacobian);
  J.setZero();
  // A left inverse of the plus Jacobian: its rotation columns are orthogonal, each of squared
  // norm 2, and v = dt + [t]x omega undoes the rotation's effect on t.
  const Eigen::Matrix<double, 3, 9> omega_of_R = 0.5 * plus.block<9, 3>(0, 0).transpose();
  J.block<3, 9>(0, 0) = omega_of_R;
  J.block<3, 9>(3, 0) = skew(t) * omega_of_R;
  J.block<3, 3>(3, 9).setIdentity();
}

void chordal_residual_ambient(const double* x_i, const double* x_j, const Eigen::Matrix3d& R_ij,
                              const Eigen::Vector3d& t_ij, double sqrt_kappa, double sqrt_tau,
                              double* residual, double* jacobian_i, double* jacobian_j) {
  const Eigen::Map<const Eigen::Matrix3d> R_i(x_i);
  const Eigen::Map<const Eigen::Matrix3d> R_j(x_j);
  const Eigen::Map<const Eigen::Vector3d> t_i(x_i + 9);
  const Eigen::Map<const Eigen::Vector3d> t_j(x_j + 9);
  mat3(residual) = sqrt_kappa * (R_j - R_i * R_ij);
  vec3(residual + 9) = sqrt_tau * (t_j - t_i - R_i * t_ij);
  if (jacobian_i != nullptr) {
    Eigen::Map<AmbientJacobian> J(jacobian_i);
    J.setZero();
    // Row (r + 3c) of vec(R_i R_ij) is sum_k R_i(r, k) R_ij(k, c): coefficient R_ij(k, c) on the
    // ambient number of R_i(r, k), which is r + 3k.
    for (int c = 0; c < 3; ++c) {
      for (int r = 0; r < 3; ++r) {
        for (int k = 0; k < 3; ++k) J(r + 3 * c, r + 3 * k) = -sqrt_kappa * R_ij(k, c);
      }
    }
    for (int r = 0; r < 3; ++r) {
      for (int k = 0; k < 3; ++k) J(9 + r, r + 3 * k) = -sqrt_tau * t_ij(k);
      J(9 + r, 9 + r) = -sqrt_tau;
    }
  }
  if (jacobian_j != nullptr) {
    Eigen::Map<AmbientJacobian> J(jacobian_j);
    J.setZero();
    for (int k = 0; k < 9; ++k) J(k, k) = sqrt_kappa;
    for (int r = 0; r < 3; ++r) J(9 + r, 9 + r) = sqrt_tau;
  }
}

EdgeWeights edge_weights_from_information(const Eigen::Matrix<double, 6, 6>& information) {
  // g2o orders the information (translation, rotation).
  const Eigen::Matrix3d I_tt = information.topLeftCorner<3, 3>();
  const Eigen::Matrix3d I_RR = information.bottomRightCorner<3, 3>();
  EdgeWeights w;
  w.tau = 3.0 / I_tt.inverse().trace();
  w.kappa = 3.0 / (2.0 * I_RR.inverse().trace());
  return w;
}

void evaluate_chordal_residual(const Pose& pose_i, const Pose& pose_j, const Pose& measurement,
                               const EdgeWeights& weights, ChordalResidual& residual,
                               ChordalJacobian* jacobian_i, ChordalJacobian* jacobian_j) {
  const PoseBlock x_i = pose_to_block(pose_i);
  const PoseBlock x_j = pose_to_block(pose_j);
  AmbientJacobian ambient_i, ambient_j;
  chordal_residual_ambient(x_i.data(), x_j.data(), measurement.linear(), measurement.translation(),
                           std::sqrt(weights.kappa), std::sqrt(weights.tau), residual.data(),
                           jacobian_i ? ambient_i.data() : nullptr,
                           jacobian_j ? ambient_j.data() : nullptr);
  PlusJacobian plus;
  if (jacobian_i != nullptr) {
    pose_block_plus_jacobian(x_i.data(), plus.data());
    *jacobian_i = ambient_i * plus;
  }
  if (jacobian_j != nullptr) {
    pose_block_plus_jacobian(x_j.data(), plus.data());
    *jacobian_j = ambient_j * plus;
  }
}

double chordal_edge_cost(const Pose& pose_i, const Pose& pose_j, const Pose& measurement,
                         const EdgeWeights& w) {
  const Eigen::Matrix3d dR = pose_j.linear() - pose_i.linear() * measurement.linear();
  const Eigen::Vector3d dt =
      pose_j.translation() - pose_i.translation() - pose_i.linear() * measurement.translation();
  return w.kappa * dR.squaredNorm() + w.tau * dt.squaredNorm();
}

double chordal_edge_cost(const Pose& pose_i, const Pose& pose_j, const PoseGraphEdge& edge) {
  return chordal_edge_cost(pose_i, pose_j, edge.measurement,
                           edge_weights_from_information(edge.information));
}

double se_sync_objective(const PoseGraph& graph, const std::vector<double>& edge_weights) {
  double f = 0;
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    const PoseGraphEdge& edge = graph.edges[e];
    const auto from = graph.vertices.find(edge.from);
    const auto to = graph.vertices.find(edge.to);
    if (from == graph.vertices.end() || to == graph.vertices.end()) {
      throw InputError("pose graph edge " + std::to_string(e) + " (" + key_name(edge.from) +
                       " -> " + key_name(edge.to) + ") refers to an unknown vertex");
    }
    const double w = edge_weights.empty() ? 1.0 : edge_weights[e];
    if (w > 0) f += w * chordal_edge_cost(from->second, to->second, edge);
  }
  return f;
}

}  // namespace mm::pgo
