#pragma once
// Classic marching cubes over the observed voxels of a TSDF volume (docs/fusion.md).

#include "multimesh/data/mesh.h"
#include "multimesh/tsdf/tsdf_volume.h"

namespace mm::meshing {

struct MeshingOptions {
  /// A cube is meshed only if each of its 8 corners has weight > 0 and >= min_weight: faces next to
  /// barely observed voxels are dropped.
  float min_weight = 0.0f;
  bool compute_normals = true;  ///< area-weighted vertex normals, facing the observed side
  bool colors = true;           ///< vertex colours (if the volume integrates colour)
};

/// The zero crossing of the distance field as a triangle mesh. Vertices lie on voxel edges, one per
/// crossed edge, shared by every triangle using that edge; positions and colours are interpolated
/// linearly along the edge. Triangles wind counter-clockwise seen from the observed (positive)
/// side. Vertex and triangle order depend only on the volume, not on the thread count.
TriangleMesh extract_mesh(const tsdf::TsdfVolume& volume, const MeshingOptions& options = {});

}  // namespace mm::meshing
