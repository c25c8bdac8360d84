#include "deformation_energy.h"

#include <ceres/manifold.h>

#include <cmath>

#include "residuals.h"

namespace mm::deform {

void add_deformation_energy(const EnergyGraph& graph, const DeformationOptions& options,
                            EnergyVariables& x, ceres::Problem& problem) {
  // One manifold for every rotation, made when first needed: the problem owns it once set.
  ceres::Manifold* manifold = nullptr;
  const auto quaternion_manifold = [&manifold] {
    if (!manifold) manifold = new ceres::EigenQuaternionManifold;
    return manifold;
  };
  const double sqrt_anchor = std::sqrt(options.anchor_weight);
  const double sqrt_rigidity = std::sqrt(options.rigidity_weight);
  const double sqrt_observation = std::sqrt(options.observation_weight);
  const std::vector<Eigen::Vector3d>& g = graph.node_positions;

  for (std::size_t i = 0; i < graph.keyframes.size(); ++i) {
    double* q = x.keyframe_rotations[i].coeffs().data();
    problem.AddResidualBlock(
        AnchorResidual::create(graph.keyframes[i].T_world_camera_optimised, sqrt_anchor), nullptr,
        q, x.keyframe_translations[i].data());
    problem.SetManifold(q, quaternion_manifold());
  }
  for (const auto& [a, b] : graph.edges) {
    for (const auto& [k, l] : {std::pair{a, b}, std::pair{b, a}}) {
      problem.AddResidualBlock(RigidityResidual::create(g[l] - g[k], sqrt_rigidity), nullptr,
                               x.node_rotations[k].coeffs().data(), x.node_translations[k].data(),
                               x.node_translations[l].data());
    }
  }
  for (Eigen::Quaterniond& node_rotation : x.node_rotations) {
    double* q = node_rotation.coeffs().data();
    if (!problem.HasParameterBlock(q)) continue;  // a node without neighbours has no R_k term
    problem.SetManifold(q, quaternion_manifold());
    if (!options.node_rotations) problem.SetParameterBlockConstant(q);
  }
  for (std::size_t i = 0; i < graph.keyframes.size(); ++i) {
    // g~_il = (X_i^odom)^-1 g_l: where keyframe i's camera saw node l when the mesh was fused.
    const Pose odom_inverse = graph.keyframes[i].T_odom_camera.inverse();
    for (std::uint32_t l : graph.observed[i]) {
      problem.AddResidualBlock(ObservationResidual::create(odom_inverse * g[l], sqrt_observation),
                               nullptr, x.keyframe_rotations[i].coeffs().data(),
                               x.keyframe_translations[i].data(), x.node_translations[l].data());
    }
  }
}

}  // namespace mm::deform
