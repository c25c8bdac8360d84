#pragma once
// The least-squares core that both registrations share: pairs of a moved source point and a
// target plane, their Tukey-weighted normal equations, the Gauss-Newton step of the maximum a
// posteriori pose, and what the pairs measured of the pose (its information). The two differ only
// in how they pair points: projectively between depth frames (icp.cpp), by nearest neighbour
// between surfaces (surface_icp.cpp).

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <vector>

#include "multimesh/data/pose.h"
#include "multimesh/registration/icp.h"

namespace mm::registration::detail {

/// A sample paired with a target point: q = T s in the target frame, the target's normal n, the
/// point-to-plane residual r = n . (q - p), the sample's lever arm (its distance from the
/// target's viewpoint), which scales the rotation columns for the conditioning, and the sample's
/// own normal turned into the target frame (the two normals' disagreement measures their noise).
struct Pair {
  Eigen::Vector3d q;
  Eigen::Vector3d n;
  double r;
  double lever;
  Eigen::Vector3d source_n;
};

/// Normal equations of one iteration: J^T W J and J^T W r over the pairs, with the update
/// xi = (omega, v) acting on the left, T <- exp(xi) T, in the target frame.
struct NormalEquations {
  Eigen::Matrix<double, 6, 6> JtJ = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> Jtr = Eigen::Matrix<double, 6, 1>::Zero();
  std::size_t pairs = 0;  ///< pairs with a non-zero weight
  double squared_residuals = 0;
  double lever_sum = 0;
  /// For the normals' noise (pairs_information): the weights' sum, the weighted squared
  /// disagreement of the paired normals, and the weighted first and second moments of q.
  double weight_sum = 0;
  double normal_disagreement = 0;
  Eigen::Vector3d q_sum = Eigen::Vector3d::Zero();
  Eigen::Matrix3d qqT_sum = Eigen::Matrix3d::Zero();
};

/// The Gaussian prior on the starting pose (per-axis sigmas; 0 = none) and how many pairs make one
/// independent measurement (IcpOptions::residual_correlation).
struct SolveSettings {
  double tukey_scales = 4.685;
  double prior_translation_sigma = 0;
  double prior_rotation_sigma = 0;
  double residual_correlation = 1;
};

/// Linearises the Tukey-weighted point-to-plane residuals (weights at `tukey_scales` robust
/// scales of this iteration's residuals). `scratch` is reused memory.
NormalEquations linearise(const std::vector<Pair>& pairs, double tukey_scales,
                          std::vector<double>& scratch);

/// The smallest eigenvalue of J^T J / pairs with the rotation columns divided by the mean lever
/// arm, so that both halves are unitless: 0 to rounding when some motion slides the source along
/// the surfaces (one plane).
double conditioning(const NormalEquations& eq);

/// One Gauss-Newton step of the maximum a posteriori pose from T (the start T_start carries the
/// prior, if any); without a prior the step is damped by a millionth of the matrix's trace.
Eigen::Matrix<double, 6, 1> gauss_newton_step(const NormalEquations& eq, const Pose& T,
                                              const Pose& T_start, const SolveSettings& s);

/// The pairs' Hessian over their variance (mean square residual times the residual correlation):
/// what they measured of the pose, in linearise's left tangent (omega, v) in the target frame.
/// The Hessian is freed of what the target normals' own noise adds to it (its expectation, from
/// the noise the paired normals' disagreement measures): a noisy normal tilts every pair's
/// Jacobian a little, and thousands of them would otherwise claim to hold a direction that the
/// surfaces do not (sliding along a corridor). Directions left with no information keep a
/// 1e-12 of the largest eigenvalue, so the matrix stays positive definite.
Eigen::Matrix<double, 6, 6> pairs_information(const NormalEquations& eq,
                                              double residual_correlation);

/// The prior's information in the same left tangent: diag(1/sigma_r^2, 1/sigma_t^2); zero without
/// a prior.
Eigen::Matrix<double, 6, 6> prior_information(const SolveSettings& s);

/// An information over the left update (omega, v) at T as the information of a right
/// perturbation T exp(delta) in the source frame, ordered (translation, rotation) as a pose
/// graph's edges are.
Eigen::Matrix<double, 6, 6> as_edge_information(const Eigen::Matrix<double, 6, 6>& left,
                                                const Pose& T);

/// The update of linearise's model: turn by omega, then move by v (both in the target frame).
Pose exp_se3_left(const Eigen::Matrix<double, 6, 1>& xi);

/// The iteration both registrations run: pair, linearise, step, until the update is below
/// `convergence` at the final gate or `max_iterations` ran. The gate starts at `initial_gate` and
/// shrinks by `gate_shrink` per iteration down to `final_gate`.
struct IterationSettings {
  int max_iterations = 30;
  double initial_gate = 0.05;
  double final_gate = 0.03;
  double gate_shrink = 0.7;
  double convergence = 1e-4;
  SolveSettings solve;
};

/// Runs the iteration from T_start over `samples` source samples; `associate(T, gate, pairs)`
/// refills `pairs` with the samples moved by T and paired within `gate`.
template <typename Associate>
IcpResult iterate(const Pose& T_start, std::size_t samples, const IterationSettings& s,
                  Associate&& associate) {
  IcpResult result;
  result.T_target_source = T_start;
  result.samples = samples;
  double gate = s.initial_gate;
  // Reused by every iteration instead of allocated anew (the 251 synthetic closures, one thread:
  // 10.4 -> 10.1 s, same poses).
  std::vector<Pair> pairs;
  pairs.reserve(samples);
  std::vector<double> scratch;
  for (int it = 0; it < s.max_iterations && samples > 0; ++it) {
    associate(result.T_target_source, gate, pairs);
    const NormalEquations eq = linearise(pairs, s.solve.tukey_scales, scratch);
    result.iterations = it + 1;
    result.correspondences = eq.pairs;
    result.rms = eq.pairs ? std::sqrt(eq.squared_residuals / double(eq.pairs)) : 0.0;
    if (eq.pairs < 6) break;  // fewer pairs than unknowns
    result.conditioning = conditioning(eq);
    const Eigen::Matrix<double, 6, 6> measured =
        pairs_information(eq, s.solve.residual_correlation);
    result.information = as_edge_information(measured, result.T_target_source);
    result.posterior_information =
        as_edge_information(measured + prior_information(s.solve), result.T_target_source);
    const Eigen::Matrix<double, 6, 1> xi =
        gauss_newton_step(eq, result.T_target_source, T_start, s.solve);
    if (!xi.allFinite()) break;
    result.T_target_source = exp_se3_left(xi) * result.T_target_source;
    const bool gate_final = gate <= s.final_gate;
    if (gate_final && xi.head<3>().norm() < s.convergence && xi.tail<3>().norm() < s.convergence) {
      result.converged = true;
      break;
    }
    gate = std::max(gate * s.gate_shrink, s.final_gate);
  }
  result.overlap = samples == 0 ? 0.0 : double(result.correspondences) / double(samples);
  return result;
}

}  // namespace mm::registration::detail
