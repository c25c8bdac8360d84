#pragma once
// The invariants of a mesh any reader returns: attributes one per vertex, indices in range.

#include <cmath>

#include "fuzz_input.h"
#include "multimesh/data/mesh.h"

namespace mm::fuzz {

inline void check_mesh(const TriangleMesh& mesh) {
  const std::size_t n = mesh.vertices.size();
  MM_FUZZ_CHECK(mesh.normals.empty() || mesh.normals.size() == n);
  MM_FUZZ_CHECK(mesh.colors.empty() || mesh.colors.size() == n);
  MM_FUZZ_CHECK(mesh.robot_ids.empty() || mesh.robot_ids.size() == n);
  for (const Eigen::Vector3f& v : mesh.vertices) MM_FUZZ_CHECK(v.allFinite());
  for (const Eigen::Vector3i& t : mesh.triangles) {
    for (int k = 0; k < 3; ++k) MM_FUZZ_CHECK(t[k] >= 0 && std::size_t(t[k]) < n);
  }
}

}  // namespace mm::fuzz
