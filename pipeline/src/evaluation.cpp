#include "multimesh/pipeline/evaluation.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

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
  const pgo::PosePairs pairs = pgo::pair_with_ground_truth(estimate, truth);
  MatchedPositions m;
  for (std::size_t k = 0; k < pairs.estimate.size(); ++k) {
    m.estimate.push_back(pairs.estimate[k].translation());
    m.truth.push_back(pairs.ground_truth[k].translation());
  }
  return m;
}

Pose align_rigid(const MatchedPositions& m) {
  if (m.estimate.size() < 3) return Pose::Identity();
  return pgo::align_rigid(m.estimate, m.truth);
}

AteFigures ate(const MatchedPositions& m, const Pose& T) {
  return pgo::position_errors(m.estimate, m.truth, T);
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

MeshFigures ReferenceSurface::figures(const TriangleMesh& map, double threshold,
                                      const std::vector<std::size_t>& part_ends) const {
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
  std::vector<double> to_map(impl_->samples.size(), std::numeric_limits<double>::infinity());
  std::size_t first = 0;
  for (const std::size_t end :
       part_ends.empty() ? std::vector<std::size_t>{map.num_triangles()} : part_ends) {
    const TriangleBvh part(map, first, end);
    const std::vector<double> to_part = distances(part, impl_->samples, threshold);
    for (std::size_t i = 0; i < to_map.size(); ++i) to_map[i] = std::min(to_map[i], to_part[i]);
    first = end;
  }
  const auto within =
      std::count_if(to_map.begin(), to_map.end(), [&](double x) { return x <= threshold; });
  f.completeness = impl_->samples.empty() ? 0.0 : double(within) / double(impl_->samples.size());
  return f;
}

MeshFigures mesh_figures(const TriangleMesh& map, const TriangleMesh& reference, double threshold,
                         double sample_spacing) {
  return ReferenceSurface(reference, sample_spacing).figures(map, threshold);
}

TriangleMesh transformed(TriangleMesh mesh, const Pose& T) {
  const Eigen::Matrix3f R = T.rotation().cast<float>();
  const Eigen::Vector3f t = T.translation().cast<float>();
  for (auto& v : mesh.vertices) v = R * v + t;
  for (auto& n : mesh.normals) n = R * n;
  return mesh;
}

}  // namespace mm::pipeline
