// Surface-to-surface distances (surface_distance.h).
//
// Samples: area-uniform and deterministic. Each triangle receives floor(e) or floor(e) + 1 samples,
// e = area / spacing^2, the extra one decided by a hash of (seed, triangle); each sample's
// barycentric coordinates come from a hash of (seed, triangle, sample). Nothing depends on thread
// scheduling.
//
// Nearest point on the other mesh's triangles: a k-d tree (nanoflann) over "cover points" of every
// triangle of the target, each tagged with its triangle. The cover points of a triangle are a
// barycentric grid fine enough that every point of the triangle lies within `h` of one of them.
// For a query x, let T* be the nearest triangle, at exact distance d*, and d0 the smallest exact
// point-triangle distance among the triangles of the k nearest cover points. Some cover point of T*
// lies within d* + h <= d0 + h of x, so once the k-th cover point is farther than d0 + h, T* was
// among the candidates and d0 = d*. We grow k until that holds (up to a cap); past the cap d0 is
// still within h of d* (d* >= (distance to the nearest cover point) - h >= d0 - h). A mesh vertex
// is one cover point standing for all its triangles, so a marching-cubes mesh adds no duplicates.

#include "multimesh/meshing/surface_distance.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <memory>
#include <nanoflann.hpp>
#include <numeric>
#include <vector>

#include "multimesh/data/splitmix.h"

namespace mm::meshing {
namespace {

using Vec3 = Eigen::Vector3d;

/// Uniform in [0, 1) from a hash of three integers.
double unit_hash(std::uint64_t seed, std::uint64_t a, std::uint64_t b) {
  const std::uint64_t h =
      splitmix64(splitmix64(splitmix64(seed) ^ a) ^ (b * 0xD6E8FEB86659FD93ull));
  return double(h >> 11) * (1.0 / 9007199254740992.0);
}

struct Triangle {
  Vec3 a, b, c;
};

Triangle triangle_of(const TriangleMesh& mesh, std::size_t t) {
  const Eigen::Vector3i& f = mesh.triangles[t];
  return {mesh.vertices[f[0]].cast<double>(), mesh.vertices[f[1]].cast<double>(),
          mesh.vertices[f[2]].cast<double>()};
}

bool valid_face(const TriangleMesh& mesh, const Eigen::Vector3i& f) {
  const int n = int(mesh.vertices.size());
  return f[0] >= 0 && f[1] >= 0 && f[2] >= 0 && f[0] < n && f[1] < n && f[2] < n;
}

/// Cover points of every triangle in a k-d tree: the mesh's vertices (each once, standing for all
/// its triangles) and, for triangles longer than h, the inner points of a barycentric grid.
class TriangleLocator {
 public:
  TriangleLocator(const TriangleMesh& mesh, double spacing) : mesh_(mesh) {
    // h: the larger of the sampling spacing and the median longest edge, so that a typical
    // marching-cubes triangle is covered by its three corners and a large one by a grid.
    std::vector<double> longest(mesh.triangles.size(), 0.0);
    std::vector<std::uint32_t> incident_count(mesh.vertices.size() + 1, 0);
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
      if (!valid_face(mesh, mesh.triangles[t])) continue;
      const Triangle tri = triangle_of(mesh, t);
      longest[t] =
          std::max({(tri.b - tri.a).norm(), (tri.c - tri.b).norm(), (tri.a - tri.c).norm()});
      for (int c = 0; c < 3; ++c) ++incident_count[mesh.triangles[t][c] + 1];
    }
    if (mesh.triangles.empty()) return;
    std::vector<double> sorted = longest;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double h = std::max({spacing, sorted[sorted.size() / 2], 1e-9});
    // A grid of n x n sub-triangles, n = ceil(longest / h), leaves every point of the triangle
    // within (longest / n) / sqrt(3) <= h / sqrt(3) of a grid point (the circumradius bound).
    cover_radius_ = h / std::sqrt(3.0);

    // Vertex -> incident triangles (CSR), in triangle order.
    incident_first_ = incident_count;
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v)
      incident_first_[v + 1] += incident_first_[v];
    incident_.resize(incident_first_.back());
    std::vector<std::uint32_t> fill(incident_first_.begin(), incident_first_.end() - 1);
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
      if (!valid_face(mesh, mesh.triangles[t])) continue;
      for (int c = 0; c < 3; ++c) incident_[fill[mesh.triangles[t][c]]++] = std::uint32_t(t);
    }
    for (std::size_t v = 0; v < mesh.vertices.size(); ++v) {
      if (incident_first_[v] == incident_first_[v + 1]) continue;
      points_.push_back(mesh.vertices[v]);
      owner_.push_back(std::uint32_t(v) | kVertexTag);
    }
    for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
      if (!valid_face(mesh, mesh.triangles[t])) continue;
      const int n = int(std::ceil(longest[t] / h));
      if (n < 2) continue;
      const Triangle tri = triangle_of(mesh, t);
      for (int i = 0; i <= n; ++i) {
        for (int j = 0; i + j <= n; ++j) {
          if ((i == 0 && j == 0) || i == n || j == n) continue;  // corners are vertices
          const double u = double(i) / n, v = double(j) / n;
          points_.push_back(((1 - u - v) * tri.a + u * tri.b + v * tri.c).cast<float>());
          owner_.push_back(std::uint32_t(t));
        }
      }
    }
    tree_ = std::make_unique<Tree>(3, *this, nanoflann::KDTreeSingleIndexAdaptorParams(16));
    tree_->buildIndex();
  }

  bool empty() const { return points_.empty(); }

  /// Exact distance from p to the nearest triangle (see the file comment for the bound).
  double distance(const Vec3& p) const {
    const float query[3] = {float(p.x()), float(p.y()), float(p.z())};
    double best = std::numeric_limits<double>::infinity();
    std::vector<std::uint32_t> indices, candidates;
    std::vector<float> dist_sq;
    std::size_t tried = 0;  // candidates[0, tried) have been measured
    for (std::size_t k = 8;; k *= 4) {
      k = std::min(k, points_.size());
      indices.resize(k);
      dist_sq.resize(k);
      const std::size_t found = tree_->knnSearch(query, k, indices.data(), dist_sq.data());
      candidates.resize(tried);
      for (std::size_t i = 0; i < found; ++i) {
        const std::uint32_t o = owner_[indices[i]];
        if (o & kVertexTag) {
          const std::uint32_t v = o & ~kVertexTag;
          candidates.insert(candidates.end(), incident_.begin() + incident_first_[v],
                            incident_.begin() + incident_first_[v + 1]);
        } else {
          candidates.push_back(o);
        }
      }
      std::sort(candidates.begin() + tried, candidates.end());
      candidates.erase(std::unique(candidates.begin() + tried, candidates.end()), candidates.end());
      for (std::size_t c = tried; c < candidates.size(); ++c) {
        if (std::binary_search(candidates.begin(), candidates.begin() + tried, candidates[c]))
          continue;
        const Triangle tri = triangle_of(mesh_, candidates[c]);
        best = std::min(best, (closest_point_on_triangle(p, tri.a, tri.b, tri.c) - p).norm());
      }
      std::sort(candidates.begin(), candidates.end());
      candidates.erase(std::unique(candidates.begin(), candidates.end()), candidates.end());
      tried = candidates.size();
      const double kth = found ? std::sqrt(double(dist_sq[found - 1])) : 0.0;
      if (found == points_.size() || kth > best + cover_radius_ || k >= kMaxCandidates) return best;
    }
  }

  // nanoflann dataset adaptor.
  std::size_t kdtree_get_point_count() const { return points_.size(); }
  float kdtree_get_pt(std::size_t i, std::size_t dim) const { return points_[i][int(dim)]; }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }

 private:
  static constexpr std::size_t kMaxCandidates = 512;
  static constexpr std::uint32_t kVertexTag = 0x80000000u;
  using Tree =
      nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, TriangleLocator>,
                                          TriangleLocator, 3>;
  const TriangleMesh& mesh_;
  double cover_radius_ = 0;
  std::vector<Eigen::Vector3f> points_;
  std::vector<std::uint32_t> owner_;  ///< triangle, or vertex | kVertexTag
  std::vector<std::uint32_t> incident_first_, incident_;
  std::unique_ptr<Tree> tree_;
};

std::vector<double> distances_to(const std::vector<Vec3>& samples, const TriangleMesh& to,
                                 double spacing) {
  const TriangleLocator locator(to, spacing);
  std::vector<double> d(samples.size(), std::numeric_limits<double>::infinity());
  if (locator.empty()) return d;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, samples.size(), 256), [&](const auto& r) {
    for (std::size_t i = r.begin(); i < r.end(); ++i) d[i] = locator.distance(samples[i]);
  });
  return d;
}

double quantile(std::vector<double> values, double q) {
  const std::size_t k =
      std::min(values.size() - 1, std::size_t(q * double(values.size() - 1) + 0.5));
  std::nth_element(values.begin(), values.begin() + k, values.end());
  return values[k];
}

}  // namespace

Eigen::Vector3d closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                          const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
  const Eigen::Vector3d ab = b - a, ac = c - a;
  const Eigen::Vector3d ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return a;
  const Eigen::Vector3d bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return b;
  const Eigen::Vector3d cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return c;
  // Signed areas (scaled) of the sub-triangles opposite a, b and c: negative means p projects
  // outside the face across that edge.
  const double area_c = d1 * d4 - d3 * d2;  // opposite c: edge ab
  if (area_c <= 0 && d1 >= 0 && d3 <= 0) return a + ab * (d1 / (d1 - d3));
  const double area_b = d5 * d2 - d1 * d6;  // opposite b: edge ac
  if (area_b <= 0 && d2 >= 0 && d6 <= 0) return a + ac * (d2 / (d2 - d6));
  const double area_a = d3 * d6 - d5 * d4;  // opposite a: edge bc
  if (area_a <= 0 && d4 - d3 >= 0 && d5 - d6 >= 0) {
    return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  }
  const double sum = area_a + area_b + area_c;
  // A degenerate face that reached here has no interior: its vertex a bounds the distance.
  if (!(std::abs(sum) > 0)) return a;
  return a + ab * (area_b / sum) + ac * (area_c / sum);
}

std::vector<Vec3> sample_surface(const TriangleMesh& mesh, const SurfaceSampling& sampling) {
  const std::size_t n = mesh.triangles.size();
  std::vector<double> areas(n, 0.0);
  for (std::size_t t = 0; t < n; ++t) {
    if (!valid_face(mesh, mesh.triangles[t])) continue;
    const Triangle tri = triangle_of(mesh, t);
    areas[t] = 0.5 * (tri.b - tri.a).cross(tri.c - tri.a).norm();
  }
  const double total_area = std::accumulate(areas.begin(), areas.end(), 0.0);
  if (!(total_area > 0) || !(sampling.spacing > 0)) return {};
  double per_area = 1.0 / (sampling.spacing * sampling.spacing);
  if (total_area * per_area > double(sampling.max_samples)) {
    per_area = double(sampling.max_samples) / total_area;
  }
  std::vector<std::size_t> first(n + 1, 0);
  for (std::size_t t = 0; t < n; ++t) {
    const double expected = areas[t] * per_area;
    const double whole = std::floor(expected);
    const bool extra = unit_hash(sampling.seed, t, ~0ull) < expected - whole;
    first[t + 1] = first[t] + std::size_t(whole) + (extra ? 1 : 0);
  }
  std::vector<Vec3> samples(first[n]);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n), [&](const auto& range) {
    for (std::size_t t = range.begin(); t < range.end(); ++t) {
      if (first[t] == first[t + 1]) continue;
      const Triangle tri = triangle_of(mesh, t);
      for (std::size_t s = first[t]; s < first[t + 1]; ++s) {
        // Uniform point in a triangle: sqrt-warped barycentrics (Osada et al. 2002).
        const double r1 = std::sqrt(unit_hash(sampling.seed, t, 2 * s));
        const double r2 = unit_hash(sampling.seed, t, 2 * s + 1);
        samples[s] = (1 - r1) * tri.a + r1 * (1 - r2) * tri.b + r1 * r2 * tri.c;
      }
    }
  });
  return samples;
}

SurfaceDistance surface_distance(const TriangleMesh& from, const TriangleMesh& to,
                                 const SurfaceSampling& sampling) {
  SurfaceDistance result;
  const std::vector<Vec3> samples = sample_surface(from, sampling);
  if (samples.empty()) return result;
  const std::vector<double> d = distances_to(samples, to, sampling.spacing);
  result.samples = d.size();
  double sum = 0, sum_sq = 0;  // summed in sample order: the same whatever the thread count
  for (double x : d) {
    sum += x;
    sum_sq += x * x;
  }
  result.mean = sum / double(d.size());
  result.rms = std::sqrt(sum_sq / double(d.size()));
  result.median = quantile(d, 0.5);
  result.p90 = quantile(d, 0.9);
  return result;
}

double symmetric_mean_distance(const TriangleMesh& a, const TriangleMesh& b,
                               const SurfaceSampling& sampling) {
  return 0.5 * (surface_distance(a, b, sampling).mean + surface_distance(b, a, sampling).mean);
}

double completeness(const TriangleMesh& reference, const TriangleMesh& map, double threshold,
                    const SurfaceSampling& sampling) {
  const std::vector<Vec3> samples = sample_surface(reference, sampling);
  if (samples.empty()) return 0.0;
  const std::vector<double> d = distances_to(samples, map, sampling.spacing);
  const auto within = std::count_if(d.begin(), d.end(), [&](double x) { return x <= threshold; });
  return double(within) / double(d.size());
}

}  // namespace mm::meshing
