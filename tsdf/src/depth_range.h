#pragma once
// The depths a pixel's measurement is used at (internal to tsdf/).

#include <algorithm>
#include <limits>

#include "multimesh/tsdf/tsdf_volume.h"

namespace mm::tsdf::detail {

/// [min_depth, max_depth] as floats, the lower end raised above 0: a depth of 0 is a missing
/// measurement (DepthImage) also when min_depth is 0. Counted as a measurement at the camera, a
/// hole's pixels became a surface 0 m away: the block search gave most tiles at a hole's rim two
/// depth clusters (one at the camera), and the behind-surface bound took the hole for an occluder
/// nearer than the surface, so a hole no longer ended the surface.
struct UsableDepths {
  float lo, hi;
};

inline UsableDepths usable_depths(const TsdfOptions& options) {
  return {std::max(float(options.min_depth), std::numeric_limits<float>::min()),
          float(options.max_depth)};
}

}  // namespace mm::tsdf::detail
