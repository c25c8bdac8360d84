#pragma once
// Per-pixel measurement planes of one depth frame (internal to tsdf/).
//
// Every voxel update measures its distance to the plane of the pixel it projects to:
// sdf(X) = n . X + offset for a camera-frame voxel centre X. With the projective distance the
// plane is z = depth scaled by the ray length (sdf = (depth - z) * ray length per unit z); with
// the point-to-plane distance it is the tangent plane through the pixel's 3D point, its normal
// estimated from the neighbouring pixels. One kernel serves both.

#include <cstddef>
#include <cstdint>
#include <vector>

#include "multimesh/data/camera.h"
#include "multimesh/data/image.h"
#include "multimesh/tsdf/tsdf_volume.h"

namespace mm::tsdf::detail {

/// Side in pixels of the tiles over which the surface extent (surface_extent.h) is measured; a
/// power of two, so that the voxel kernel finds a pixel's tile by shifts.
constexpr int kExtentTile = 4;
constexpr int kExtentTileShift = 2;

/// Per pixel p, camera frame: plane[4p .. 4p + 3] = (a, b, c, offset), so that
/// a x + b y + c z + offset is the distance along the pixel's ray, the one the truncation band is
/// tested on (a grazing plane must not reach voxels far along the ray). For the point-to-plane
/// distance, (a, b, c) is the unit normal divided by the cosine between the ray and the normal,
/// so the cosine that turns it into the distance to the plane is 1 / |(a, b, c)| (no second array
/// to read). The offset is NaN where the pixel has no depth in [min_depth, max_depth], so that
/// every distance measured to it is NaN and fails the band test. One cache line holds 4 pixels.
struct PixelPlanes {
  int width = 0, height = 0;
  std::vector<float> plane;  ///< 4 per pixel
  /// Per pixel, the variance its depth noise gives its point along the ray over the variance of
  /// a position across its footprint (noise_share in pixel_planes.cpp), for the kernel's
  /// grazing factor; 0 where the pixel has no depth.
  std::vector<float> noise_share;
  /// Per tile of kExtentTile^2 pixels (row-major, tile_cols per row): whether the visible surface
  /// ends inside it (a hole of missing pixels, or the near side of a depth jump larger than the
  /// truncation; neither scattered dropouts nor the image border end a surface), and its nearest
  /// valid depth (FLT_MAX if none).
  int tile_cols = 0, tile_rows = 0;
  std::vector<std::uint8_t> tile_edge;
  std::vector<float> tile_z_min;
  /// Per tile, the deviation of its depth noise (metres), from the second differences of depth
  /// across its pixels along rows and columns where three pixels lie on one surface; 0 where
  /// there are none. Curvature adds to it, which only errs on the side of a deeper band.
  std::vector<float> tile_noise;
  void resize(int w, int h);
};

/// Fills `planes` for `depth` (parallel over rows; the result does not depend on the threads).
void compute_pixel_planes(const DepthImage& depth, const PinholeCamera& camera,
                          const TsdfOptions& options, PixelPlanes& planes);

}  // namespace mm::tsdf::detail
