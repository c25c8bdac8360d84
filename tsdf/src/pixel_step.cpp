// Every k-th pixel of a frame (pixel_step.h).
//
// Each voxel is measured against the one pixel its centre projects to, so where a voxel spans
// many pixels (close range: a 1 cm voxel at 0.6 m covers 9 x 9 pixels of a 640 x 480 camera) most
// pixels are never read by any voxel, yet the per-pixel passes (block search, planes, surface
// extent) still cost time for each. Keeping every k-th pixel on both axes measures each voxel
// against a pixel at most k/2 pixels from the one it projects to: with k chosen so that a voxel
// at max_depth spans at least two kept pixels, a quarter of a voxel sideways at most.

#include "pixel_step.h"

#include <algorithm>
#include <cmath>

namespace mm::tsdf::detail {

int pixel_step(const TsdfOptions& options, const PinholeCamera& camera) {
  if (options.pixel_step > 0) return options.pixel_step;  // checked by TsdfVolume: at most 8
  const double pixels_per_voxel =
      options.voxel_size * std::min(camera.fx, camera.fy) / options.max_depth;
  return std::clamp(int(std::floor(pixels_per_voxel / 2)), 1, kMaxPixelStep);
}

}  // namespace mm::tsdf::detail
