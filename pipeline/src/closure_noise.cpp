#include "multimesh/pipeline/closure_noise.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

namespace mm::pipeline {
namespace {

/// chi2inv(0.99, 3): a closure whose residual is beyond this many sigma squared is no sample of
/// the noise (an outlier the robust solve rejected, or one it kept at its edge).
constexpr double kChi2Cut3 = 11.345;

}  // namespace

double clipped_sigma(const std::vector<Eigen::Vector3d>& residuals) {
  if (residuals.empty()) return 0;
  std::vector<double> components;
  for (const Eigen::Vector3d& r : residuals) {
    for (int k = 0; k < 3; ++k) components.push_back(std::abs(r[k]));
  }
  std::nth_element(components.begin(), components.begin() + components.size() / 2,
                   components.end());
  double sigma = 1.4826 * components[components.size() / 2];
  for (int pass = 0; pass < 3 && sigma > 0; ++pass) {
    double sum = 0;
    std::size_t kept = 0;
    for (const Eigen::Vector3d& r : residuals) {
      if (r.squaredNorm() > kChi2Cut3 * sigma * sigma) continue;
      sum += r.squaredNorm();
      ++kept;
    }
    if (kept == 0) break;
    sigma = std::sqrt(sum / (3.0 * double(kept)));
  }
  return sigma;
}

ClosureNoiseEstimate estimate_closure_noise(const PoseGraph& solved,
                                            const std::vector<std::size_t>& edges) {
  std::vector<Eigen::Vector3d> translation, rotation;
  for (std::size_t e : edges) {
    const PoseGraphEdge& edge = solved.edges.at(e);
    const Pose residual = edge.measurement.inverse() * solved.vertices.at(edge.from).inverse() *
                          solved.vertices.at(edge.to);
    const Eigen::AngleAxisd aa(residual.linear());
    translation.push_back(residual.translation());
    rotation.push_back(aa.angle() * aa.axis());
  }
  ClosureNoiseEstimate estimate;
  if (edges.size() < 6) return estimate;
  estimate.closures = edges.size();
  estimate.translation_sigma = clipped_sigma(translation);
  estimate.rotation_sigma = clipped_sigma(rotation);
  return estimate;
}

}  // namespace mm::pipeline
