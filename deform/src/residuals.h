#pragma once
// The three terms of eq. 11 as Ceres cost functors. Rotations are Eigen quaternions (x, y, z, w in
// memory, EigenQuaternionManifold); translations are 3-vectors. A control node M_k = (R_k, t_k)
// follows the seed's convention: t_k is the node's new position (t_k = g_k when undeformed).
// Included only by deformation_energy.cpp, so Ceres stays out of the public headers.

#include <ceres/autodiff_cost_function.h>
#include <ceres/rotation.h>

#include <Eigen/Geometry>

#include "multimesh/data/pose.h"

namespace mm::deform {

/// Eq. 11, first term: ||X_i ⊟ Xbar_i||^2_{Σx}, with Σx = I / anchor_weight.
/// X ⊟ Xbar = Log(Xbar^-1 X) on SO(3) x R^3: the translation part is Rbar^T (t - tbar) (the error
/// seen in Xbar's frame), the rotation part the angle-axis vector of qbar^-1 q (exact, and with
/// ceres::QuaternionToAngleAxis insensitive to the quaternion's sign).
struct AnchorResidual {
  AnchorResidual(const Pose& X_bar, double sqrt_weight)
      : q_bar(X_bar.linear()), t_bar(X_bar.translation()), sqrt_weight(sqrt_weight) {}

  template <typename T>
  bool operator()(const T* q_ptr, const T* t_ptr, T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q(q_ptr);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t(t_ptr);
    const Eigen::Quaternion<T> q_bar_inverse = q_bar.conjugate().cast<T>();
    const Eigen::Matrix<T, 3, 1> dt = q_bar_inverse * (t - t_bar.cast<T>());
    const Eigen::Quaternion<T> dq = q_bar_inverse * q;
    const T dq_wxyz[4] = {dq.w(), dq.x(), dq.y(), dq.z()};
    T angle_axis[3];
    ceres::QuaternionToAngleAxis(dq_wxyz, angle_axis);
    for (int i = 0; i < 3; ++i) {
      residual[i] = T(sqrt_weight) * dt[i];
      residual[3 + i] = T(sqrt_weight) * angle_axis[i];
    }
    return true;
  }

  static ceres::CostFunction* create(const Pose& X_bar, double sqrt_weight) {
    return new ceres::AutoDiffCostFunction<AnchorResidual, 6, 4, 3>(
        new AnchorResidual(X_bar, sqrt_weight));
  }

  Eigen::Quaterniond q_bar;
  Eigen::Vector3d t_bar;
  double sqrt_weight;
};

/// Eq. 11, second term, for one directed edge k -> l: R_k (g_l - g_k) + t_k - t_l, Σ = I / weight.
/// Node k, moved rigidly by (R_k, t_k), predicts where its neighbour l lands: its original offset
/// g_l - g_k turned by R_k, added to k's new position t_k. The residual is how far t_l is from it.
/// Without node rotations R_k is held at identity and this says: keep the offset g_l - g_k.
struct RigidityResidual {
  RigidityResidual(const Eigen::Vector3d& offset_kl, double sqrt_weight)
      : offset_kl(offset_kl), sqrt_weight(sqrt_weight) {}

  template <typename T>
  bool operator()(const T* q_k_ptr, const T* t_k_ptr, const T* t_l_ptr, T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q_k(q_k_ptr);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t_k(t_k_ptr);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t_l(t_l_ptr);
    Eigen::Map<Eigen::Matrix<T, 3, 1>> r(residual);
    r = T(sqrt_weight) * (q_k * offset_kl.cast<T>() + t_k - t_l);
    return true;
  }

  static ceres::CostFunction* create(const Eigen::Vector3d& offset_kl, double sqrt_weight) {
    return new ceres::AutoDiffCostFunction<RigidityResidual, 3, 4, 3, 3>(
        new RigidityResidual(offset_kl, sqrt_weight));
  }

  Eigen::Vector3d offset_kl;  ///< g_l - g_k
  double sqrt_weight;
};

/// Eq. 11, third term, for keyframe i observing node l: R_i^X g~_il + t_i^X - t_l, Σ = I / weight.
/// g~_il = (X_i^odom)^-1 g_l is where the keyframe's camera saw the node when the mesh was fused;
/// mapped out by the keyframe's deformed pose X_i it is where the node belongs now, which is where
/// t_l must be. At the optimum with X_i = Xbar_i: t_l = Xbar_i (X_i^odom)^-1 g_l.
struct ObservationResidual {
  ObservationResidual(const Eigen::Vector3d& g_in_camera, double sqrt_weight)
      : g_in_camera(g_in_camera), sqrt_weight(sqrt_weight) {}

  template <typename T>
  bool operator()(const T* q_i_ptr, const T* t_i_ptr, const T* t_l_ptr, T* residual) const {
    const Eigen::Map<const Eigen::Quaternion<T>> q_i(q_i_ptr);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t_i(t_i_ptr);
    const Eigen::Map<const Eigen::Matrix<T, 3, 1>> t_l(t_l_ptr);
    Eigen::Map<Eigen::Matrix<T, 3, 1>> r(residual);
    r = T(sqrt_weight) * (q_i * g_in_camera.cast<T>() + t_i - t_l);
    return true;
  }

  static ceres::CostFunction* create(const Eigen::Vector3d& g_in_camera, double sqrt_weight) {
    return new ceres::AutoDiffCostFunction<ObservationResidual, 3, 4, 3, 3>(
        new ObservationResidual(g_in_camera, sqrt_weight));
  }

  Eigen::Vector3d g_in_camera;  ///< g~_il
  double sqrt_weight;
};

}  // namespace mm::deform
