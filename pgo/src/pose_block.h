#pragma once
// A pose as the solver stores it: 12 numbers [vec(R) column-major (9), t (3)], moved on SE(3) by a
// rigid motion on the left: R <- Exp(omega) R, t <- Exp(omega) t + v (tangent (omega, v), 6
// numbers; chordal_residual.cpp says why on the left). Storing R itself makes the chordal residual
// linear in the parameters, so its ambient Jacobian is constant per edge.

#include <Eigen/Core>

#include "multimesh/data/pose.h"

namespace mm::pgo {

constexpr int kPoseAmbientSize = 12;
constexpr int kPoseTangentSize = 6;

using PoseBlock = Eigen::Matrix<double, kPoseAmbientSize, 1>;
using AmbientJacobian = Eigen::Matrix<double, 12, kPoseAmbientSize, Eigen::RowMajor>;
using PlusJacobian = Eigen::Matrix<double, kPoseAmbientSize, kPoseTangentSize, Eigen::RowMajor>;

PoseBlock pose_to_block(const Pose& pose);
/// The rotation is re-orthonormalised (nearest rotation) to absorb rounding.
Pose block_to_pose(const double* block);

void pose_block_plus(const double* x, const double* delta, double* x_plus);
/// d Plus(x, delta) / d delta at delta = 0: d vec(R)/d omega_k = vec([e_k]x R), d t/d omega =
/// -[t]x, d t/d v = I.
void pose_block_plus_jacobian(const double* x, double* jacobian_row_major_12x6);
void pose_block_minus(const double* y, const double* x, double* delta);
/// d Minus(y, x) / d y at y = x: a left inverse of the plus Jacobian.
void pose_block_minus_jacobian(const double* x, double* jacobian_row_major_6x12);

/// The seed's chordal residual and its Jacobians with respect to the 12 ambient numbers of each
/// pose (derivation in chordal_residual.cpp). Jacobian pointers may be null.
void chordal_residual_ambient(const double* x_i, const double* x_j, const Eigen::Matrix3d& R_ij,
                              const Eigen::Vector3d& t_ij, double sqrt_kappa, double sqrt_tau,
                              double* residual, double* jacobian_i, double* jacobian_j);

}  // namespace mm::pgo
