#pragma once
// How far behind its surface a pixel's measurement is trusted (internal to tsdf/; see
// TsdfOptions::bound_behind_band and docs/fusion.md).
//
// A view that sees face A of a convex edge while the other face B is turned away (the edge is a
// silhouette) would mark voxels beyond B, outside the object, as inside: they lie behind A's
// tangent plane along the view's rays. Along a ray through A at lateral distance L from the
// silhouette, the ray leaves the object no earlier than L behind A's plane (the exit depth is
// L / sin of the angle between ray and B, at least L). So a pixel's band behind the surface is cut
// to its lateral distance to the nearest place where the visible surface ends: the surface is only
// trusted to extend behind itself as far as it visibly extends sideways.

#include <vector>

#include "multimesh/data/camera.h"
#include "multimesh/tsdf/tsdf_volume.h"
#include "pixel_planes.h"

namespace mm::tsdf::detail {

/// Per tile of `planes` (same layout as PixelPlanes::tile_edge): minus the deepest distance
/// behind the surface (metres, negative) that its pixels' measurements may update:
/// -clamp(lateral distance to the nearest edge tile, min_behind_band_voxels * voxel_size,
/// truncation). The lateral distance is a lower bound: the exact distance between the two tiles'
/// centres less the extent of the two tiles, at the tile's nearest depth. Separable and linear in
/// the tiles (a pass per tile row, then the lower envelope of parabolas along each column),
/// parallel over rows and columns; the result does not depend on the threads.
/// Working memory kept between frames (fresh pages would cost more than the transform).
struct ExtentScratch {
  std::vector<int> row_distance;
  std::vector<float> row_source_z, source_z;
  std::vector<long> distance2;
};

void compute_behind_limits(const PixelPlanes& planes, const PinholeCamera& camera,
                           const TsdfOptions& options, ExtentScratch& scratch,
                           std::vector<float>& neg_limit);

}  // namespace mm::tsdf::detail
