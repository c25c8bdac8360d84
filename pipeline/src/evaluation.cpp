#include "multimesh/pipeline/evaluation.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

#include "multimesh/meshing/surface_distance.h"

namespace mm::pipeline {

void MatchedPositions::append(const MatchedPositions& other) {
  estimate.insert(estimate.end(), other.estimate.begin(), other.estimate.end());
  truth.insert(truth.end(), other.truth.begin(), other.truth.end());
}

MatchedPositions match_positions(const Trajectory& estimate, const Trajectory& truth) {
  MatchedPositions m;
  for (const StampedPose& p : estimate.poses()) {
    const auto t = truth.at(p.timestamp);
    if (!t) continue;
    m.estimate.push_back(p.pose.translation());
    m.truth.push_back(t->translation());
  }
  return m;
}

Pose align_rigid(const MatchedPositions& m) {
  Pose T = Pose::Identity();
  const std::size_t n = m.estimate.size();
  if (n < 3) return T;
  Eigen::Vector3d mean_e = Eigen::Vector3d::Zero(), mean_t = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    mean_e += m.estimate[i];
    mean_t += m.truth[i];
  }
  mean_e /= double(n);
  mean_t /= double(n);
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();  // sum (t - mean_t)(e - mean_e)^T
  for (std::size_t i = 0; i < n; ++i) {
    H += (m.truth[i] - mean_t) * (m.estimate[i] - mean_e).transpose();
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d S = Eigen::Matrix3d::Identity();
  if ((svd.matrixU() * svd.matrixV().transpose()).determinant() < 0) S(2, 2) = -1;
  T.linear() = svd.matrixU() * S * svd.matrixV().transpose();
  T.translation() = mean_t - T.linear() * mean_e;
  return T;
}

AteFigures ate(const MatchedPositions& m, const Pose& T) {
  AteFigures f;
  f.pairs = m.estimate.size();
  if (f.pairs == 0) return f;
  double sum_sq = 0, sum = 0;
  for (std::size_t i = 0; i < f.pairs; ++i) {
    const double e = (T * m.estimate[i] - m.truth[i]).norm();
    sum_sq += e * e;
    sum += e;
    f.max = std::max(f.max, e);
  }
  f.rmse = std::sqrt(sum_sq / double(f.pairs));
  f.mean = sum / double(f.pairs);
  return f;
}

MeshFigures mesh_figures(const TriangleMesh& map, const TriangleMesh& reference, double threshold,
                         double sample_spacing) {
  MeshFigures f;
  f.map_triangles = map.num_triangles();
  if (map.triangles.empty() || reference.triangles.empty()) return f;
  meshing::SurfaceSampling sampling;
  sampling.spacing = sample_spacing;
  const meshing::SurfaceDistance d = meshing::surface_distance(map, reference, sampling);
  f.accuracy_mean_m = d.mean;
  f.accuracy_median_m = d.median;
  f.completeness = meshing::completeness(reference, map, threshold, sampling);
  return f;
}

TriangleMesh transformed(const TriangleMesh& mesh, const Pose& T) {
  TriangleMesh out = mesh;
  const Eigen::Matrix3f R = T.rotation().cast<float>();
  const Eigen::Vector3f t = T.translation().cast<float>();
  for (auto& v : out.vertices) v = R * v + t;
  for (auto& n : out.normals) n = R * n;
  return out;
}

}  // namespace mm::pipeline
