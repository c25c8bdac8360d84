#include "multimesh/pipeline/evaluation.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>

#include "multimesh/meshing/surface_distance.h"
#include "triangle_bvh.h"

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

namespace {

std::vector<Eigen::Vector3d> samples_of(const TriangleMesh& mesh, double spacing,
                                        std::size_t max_samples) {
  meshing::SurfaceSampling sampling;
  sampling.spacing = spacing;
  sampling.max_samples = max_samples;
  return meshing::sample_surface(mesh, sampling);
}

/// Distances from every point to the surface in `bvh` (within `radius`), in parallel.
std::vector<double> distances(const TriangleBvh& bvh, const std::vector<Eigen::Vector3d>& points,
                              double radius) {
  std::vector<double> d(points.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, points.size(), 1024), [&](const auto& r) {
    for (std::size_t i = r.begin(); i < r.end(); ++i) d[i] = bvh.distance(points[i], radius);
  });
  return d;
}

}  // namespace

struct ReferenceSurface::Impl {
  Impl(const TriangleMesh& reference, double spacing, std::size_t max_samples)
      : bvh(reference),
        samples(samples_of(reference, spacing, max_samples)),
        spacing(spacing),
        max_samples(max_samples) {}
  TriangleBvh bvh;
  std::vector<Eigen::Vector3d> samples;
  double spacing;
  std::size_t max_samples;
};

ReferenceSurface::ReferenceSurface(const TriangleMesh& reference, double sample_spacing,
                                   std::size_t max_samples)
    : impl_(std::make_unique<Impl>(reference, sample_spacing, max_samples)) {}

ReferenceSurface::~ReferenceSurface() = default;

std::size_t ReferenceSurface::samples() const { return impl_->samples.size(); }

MeshFigures ReferenceSurface::figures(const TriangleMesh& map, double threshold) const {
  MeshFigures f;
  f.map_triangles = map.num_triangles();
  const std::vector<Eigen::Vector3d> map_samples =
      samples_of(map, impl_->spacing, impl_->max_samples);
  if (map_samples.empty() || impl_->bvh.empty()) return f;
  std::vector<double> d =
      distances(impl_->bvh, map_samples, std::numeric_limits<double>::infinity());
  double sum = 0;  // in sample order: the same whatever the thread count
  for (double x : d) sum += x;
  f.accuracy_mean_m = sum / double(d.size());
  std::nth_element(d.begin(), d.begin() + d.size() / 2, d.end());
  f.accuracy_median_m = d[d.size() / 2];

  // Completeness asks only "within the threshold?": the search radius stops each query there.
  const TriangleBvh map_bvh(map);
  const std::vector<double> to_map = distances(map_bvh, impl_->samples, threshold);
  const auto within =
      std::count_if(to_map.begin(), to_map.end(), [&](double x) { return x <= threshold; });
  f.completeness = impl_->samples.empty() ? 0.0 : double(within) / double(impl_->samples.size());
  return f;
}

MeshFigures mesh_figures(const TriangleMesh& map, const TriangleMesh& reference, double threshold,
                         double sample_spacing) {
  return ReferenceSurface(reference, sample_spacing).figures(map, threshold);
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
