#pragma once
// Exact point-to-surface distances through Embree's point queries: a bounding-volume hierarchy over
// the triangles of a mesh, searched within a radius that shrinks as closer triangles are found.
// Queries are independent and may run from many threads at once.

#include <limits>
#include <memory>

#include "multimesh/data/mesh.h"

namespace mm::pipeline {

class TriangleBvh {
 public:
  /// Keeps a reference to `mesh`: it must outlive the BVH. Faces with an index out of range are
  /// left out.
  explicit TriangleBvh(const TriangleMesh& mesh);
  /// Over triangles [first_triangle, end_triangle) of `mesh` only (one part of a concatenation).
  TriangleBvh(const TriangleMesh& mesh, std::size_t first_triangle, std::size_t end_triangle);
  ~TriangleBvh();
  TriangleBvh(const TriangleBvh&) = delete;
  TriangleBvh& operator=(const TriangleBvh&) = delete;

  bool empty() const;

  /// Distance from `p` to the nearest point of the mesh's triangles, or +infinity if none lies
  /// within `radius` (a finite radius lets the search stop early: completeness only asks whether
  /// the surface is within a threshold).
  double distance(const Eigen::Vector3d& p,
                  double radius = std::numeric_limits<double>::infinity()) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mm::pipeline
