#include "multimesh/pipeline/evaluation.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <limits>

#include "multimesh/data/splitmix.h"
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

/// Uniform in [0, 1) from (seed, a, b): the samples do not depend on the order they are drawn in.
double unit_hash(std::uint64_t seed, std::uint64_t a, std::uint64_t b) {
  const std::uint64_t h = splitmix64(splitmix64(splitmix64(seed) ^ a) + b);
  return double(h >> 11) * (1.0 / 9007199254740992.0);
}

/// More samples than this and the spacing is widened: a mean over millions of points is already
/// exact to far below a millimetre, and memory stays bounded on large maps.
constexpr double kMaxSamples = 4e6;

bool valid_face(const TriangleMesh& mesh, const Eigen::Vector3i& f) {
  return f.minCoeff() >= 0 && f.maxCoeff() < int(mesh.vertices.size());
}

double triangle_area(const TriangleMesh& mesh, const Eigen::Vector3i& f) {
  const Eigen::Vector3d a = mesh.vertices[f[0]].cast<double>();
  return 0.5 * (mesh.vertices[f[1]].cast<double>() - a)
                   .cross(mesh.vertices[f[2]].cast<double>() - a)
                   .norm();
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

std::vector<Eigen::Vector3d> sample_surface(const TriangleMesh& mesh, double spacing,
                                            std::uint64_t seed) {
  const std::size_t n = mesh.triangles.size();
  std::vector<double> area(n, 0.0);
  double total = 0;
  for (std::size_t t = 0; t < n; ++t) {
    if (valid_face(mesh, mesh.triangles[t])) area[t] = triangle_area(mesh, mesh.triangles[t]);
    total += area[t];
  }
  if (!(total > 0) || !(spacing > 0)) return {};
  const double per_area = std::min(1.0 / (spacing * spacing), kMaxSamples / total);
  std::vector<std::size_t> first(n + 1, 0);
  for (std::size_t t = 0; t < n; ++t) {
    const double expected = area[t] * per_area;
    const double whole = std::floor(expected);
    const bool extra = unit_hash(seed, t, ~0ull) < expected - whole;
    first[t + 1] = first[t] + std::size_t(whole) + (extra ? 1 : 0);
  }
  std::vector<Eigen::Vector3d> samples(first[n]);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const auto& r) {
    for (std::size_t t = r.begin(); t < r.end(); ++t) {
      const Eigen::Vector3i& f = mesh.triangles[t];
      for (std::size_t s = first[t]; s < first[t + 1]; ++s) {
        // Uniform in the triangle: the square root warps the first coordinate so that the
        // density does not pile up at vertex a (Osada et al., "Shape distributions", 2002).
        const double r1 = std::sqrt(unit_hash(seed, t, 2 * s));
        const double r2 = unit_hash(seed, t, 2 * s + 1);
        samples[s] = (1 - r1) * mesh.vertices[f[0]].cast<double>() +
                     r1 * (1 - r2) * mesh.vertices[f[1]].cast<double>() +
                     r1 * r2 * mesh.vertices[f[2]].cast<double>();
      }
    }
  });
  return samples;
}

struct ReferenceSurface::Impl {
  Impl(const TriangleMesh& reference, double spacing)
      : bvh(reference), samples(sample_surface(reference, spacing)), spacing(spacing) {}
  TriangleBvh bvh;
  std::vector<Eigen::Vector3d> samples;
  double spacing;
};

ReferenceSurface::ReferenceSurface(const TriangleMesh& reference, double sample_spacing)
    : impl_(std::make_unique<Impl>(reference, sample_spacing)) {}

ReferenceSurface::~ReferenceSurface() = default;

std::size_t ReferenceSurface::samples() const { return impl_->samples.size(); }

MeshFigures ReferenceSurface::figures(const TriangleMesh& map, double threshold) const {
  MeshFigures f;
  f.map_triangles = map.num_triangles();
  const std::vector<Eigen::Vector3d> map_samples = sample_surface(map, impl_->spacing);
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
