#pragma once
// Seed eq. 11, the deformation graph's energy, as the residual blocks of a Ceres problem:
//   sum_i |X_i ⊟ Xbar_i|^2_Σx                                    (keyframes stay at their optimised
//   poses)
// + sum_k sum_{l in N(k)} |R_k (g_l - g_k) + t_k - t_l|^2_Σ      (neighbouring nodes move rigidly)
// + sum_i sum_{l in N(i)} |R_i g~_il + t_i - t_l|^2_Σ            (nodes stay where keyframes saw
// them) Private to deform/ (Ceres stays out of the public headers); the functors are in
// residuals.h.

#include <ceres/problem.h>

#include <Eigen/Geometry>
#include <cstdint>
#include <utility>
#include <vector>

#include "multimesh/deform/deformation_graph.h"
#include "multimesh/deform/keyframes.h"

namespace mm::deform {

/// What the energy is over, fixed during the optimisation.
struct EnergyGraph {
  const std::vector<Eigen::Vector3d>& node_positions;                 ///< g_k
  const std::vector<std::pair<std::uint32_t, std::uint32_t>>& edges;  ///< N(k), each edge once
  const std::vector<Keyframe>& keyframes;                             ///< Xbar_i and X_i^odom
  const std::vector<std::vector<std::uint32_t>>& observed;            ///< N(i), per keyframe
};

/// The unknowns of eq. 11, stored as Ceres parameter blocks: keyframe poses X_i and node
/// transforms M_k = (R_k, t_k), t_k the node's new position. Quaternions are Eigen's (x, y, z, w).
struct EnergyVariables {
  std::vector<Eigen::Quaterniond> keyframe_rotations;
  std::vector<Eigen::Vector3d> keyframe_translations;
  std::vector<Eigen::Quaterniond> node_rotations;
  std::vector<Eigen::Vector3d> node_translations;
};

/// Adds eq. 11's three sums to `problem` over the blocks of `x` (which must outlive the problem
/// and hold one entry per keyframe and per node): Σx = I / anchor_weight, Σ = I / rigidity_weight
/// for the second term and I / observation_weight for the third. Each undirected edge enters the
/// second sum both ways (every l in N(k) for every k). Rotations get Eigen's quaternion manifold;
/// without options.node_rotations the node rotations are held constant.
void add_deformation_energy(const EnergyGraph& graph, const DeformationOptions& options,
                            EnergyVariables& x, ceres::Problem& problem);

}  // namespace mm::deform
