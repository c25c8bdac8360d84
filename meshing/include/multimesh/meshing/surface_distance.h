#pragma once
// Distances between surfaces, for accuracy and completeness figures and for cross-checks between
// meshes (ours against Open3D's, a fused map against a ground-truth mesh).

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "multimesh/data/mesh.h"

namespace mm::meshing {

struct SurfaceSampling {
  double spacing = 0.005;  ///< target distance between samples on the surface, metres
  std::uint64_t seed = 1;  ///< samples are drawn deterministically from this seed
  std::size_t max_samples = 2'000'000;
};

struct SurfaceDistance {
  double mean = 0;
  double median = 0;
  double rms = 0;
  double p90 = 0;
  std::size_t samples = 0;
};

/// The point of triangle (a, b, c) nearest to p, by the Voronoi regions of its vertices, edges and
/// face (Ericson, Real-Time Collision Detection, section 5.1.5). A degenerate triangle whose
/// point falls in no vertex or edge region gives a.
Eigen::Vector3d closest_point_on_triangle(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                                          const Eigen::Vector3d& b, const Eigen::Vector3d& c);

/// Points spread uniformly by area over the mesh's triangles, about one per spacing^2 (fewer,
/// evenly, past max_samples): each triangle gets floor(e) points and one more with the remainder's
/// probability, at barycentric coordinates drawn from a hash of (seed, triangle, point). The same
/// set whatever the thread count. Triangles with an out-of-range vertex index get none.
std::vector<Eigen::Vector3d> sample_surface(const TriangleMesh& mesh,
                                            const SurfaceSampling& sampling = {});

/// One-sided: distances from points sampled uniformly by area on `from` to the surface of `to`
/// (nearest point on its triangles). Accuracy of a map is surface_distance(map, ground_truth).
SurfaceDistance surface_distance(const TriangleMesh& from, const TriangleMesh& to,
                                 const SurfaceSampling& sampling = {});

/// Mean of the two one-sided mean distances.
double symmetric_mean_distance(const TriangleMesh& a, const TriangleMesh& b,
                               const SurfaceSampling& sampling = {});

/// Fraction of the reference surface (by area, through samples) within `threshold` of `map`.
/// Completeness of a map is completeness(ground_truth, map, 0.05).
double completeness(const TriangleMesh& reference, const TriangleMesh& map, double threshold,
                    const SurfaceSampling& sampling = {});

}  // namespace mm::meshing
