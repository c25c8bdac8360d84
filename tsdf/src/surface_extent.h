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
/// -clamp(lateral distance to the nearest edge tile, min_behind_band, truncation). The lateral
/// distance is a lower bound: a chamfer distance over tiles, shrunk by its largest overestimate
/// of the Euclidean distance and by the extent of the two tiles, at the tile's nearest depth.
void compute_behind_limits(const PixelPlanes& planes, const PinholeCamera& camera,
                           const TsdfOptions& options, std::vector<float>& neg_limit);

}  // namespace mm::tsdf::detail
