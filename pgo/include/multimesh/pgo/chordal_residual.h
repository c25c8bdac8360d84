#pragma once
// The chordal pose-graph residual of the seed (section 3.1 (2)) and the SE-Sync edge weights.

#include <Eigen/Core>

#include "multimesh/data/pose_graph.h"

namespace mm::pgo {

/// Isotropic weights of one edge, read from its information matrix as SE-Sync does (the
/// information-divergence-minimising isotropic fit): tau = 3 / tr(inv(I_tt)),
/// kappa = 3 / (2 tr(inv(I_RR))). Requires a positive-definite information (checked elsewhere).
struct EdgeWeights {
  double kappa = 1;  ///< rotation weight w_R
  double tau = 1;    ///< translation weight w_t
};
EdgeWeights edge_weights_from_information(const Eigen::Matrix<double, 6, 6>& information);

using ChordalResidual = Eigen::Matrix<double, 12, 1>;
/// Jacobian of the residual with respect to a pose's tangent (omega, v), where a pose moves by a
/// rigid motion on the left: R <- Exp(omega) R, t <- Exp(omega) t + v.
using ChordalJacobian = Eigen::Matrix<double, 12, 6>;

/// r = [sqrt(kappa) vec(R_j - R_i R_ij); sqrt(tau) (t_j - t_i - R_i t_ij)] (vec is column-major),
/// so that |r|^2 = kappa |R_j - R_i R_ij|_F^2 + tau |t_j - t_i - R_i t_ij|^2, the seed's r^2.
/// Jacobians are optional (nullptr to skip).
void evaluate_chordal_residual(const Pose& pose_i, const Pose& pose_j, const Pose& measurement,
                               const EdgeWeights& weights, ChordalResidual& residual,
                               ChordalJacobian* jacobian_i = nullptr,
                               ChordalJacobian* jacobian_j = nullptr);

/// |r|^2 of one edge at the given poses: the edge's term of the SE-Sync objective (no 1/2).
double chordal_edge_cost(const Pose& pose_i, const Pose& pose_j, const PoseGraphEdge& edge);
/// The same with the edge's weights already read from its information (solvers that evaluate it
/// often).
double chordal_edge_cost(const Pose& pose_i, const Pose& pose_j, const Pose& measurement,
                         const EdgeWeights& weights);

/// The SE-Sync objective f = sum over edges of w_e * |r_e|^2 at the graph's vertices;
/// `edge_weights` (GNC weights) may be empty for all ones. Throws InputError on an edge to an
/// unknown vertex.
double se_sync_objective(const PoseGraph& graph, const std::vector<double>& edge_weights = {});

}  // namespace mm::pgo
