#pragma once
// Control nodes of the deformation graph: vertex clustering of a mesh on a regular grid.

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <utility>
#include <vector>

#include "multimesh/data/mesh.h"

namespace mm::deform {

struct ControlNodes {
  /// g_k: mean of the mesh vertices in node k's grid cell. Nodes are ordered by cell.
  std::vector<Eigen::Vector3d> positions;
  /// Node pairs (a < b) joined by an edge of a clustered triangle, sorted, unique.
  std::vector<std::pair<std::uint32_t, std::uint32_t>> edges;
  /// Clustered triangles whose three corners fell in three different cells (the simplified mesh),
  /// sorted, unique; used as occluders when deciding what a keyframe sees.
  std::vector<std::array<std::uint32_t, 3>> triangles;
};

/// Vertex clustering (Rossignac-Borrel) on a grid of edge `grid`. Throws InputError on a
/// non-finite vertex, a triangle indexing a missing vertex, or a mesh too large for the grid's
/// 21-bit cell coordinates.
ControlNodes cluster_vertices(const TriangleMesh& mesh, double grid);

}  // namespace mm::deform
