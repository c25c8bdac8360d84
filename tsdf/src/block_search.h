#pragma once
// Which 8^3 blocks a depth frame touches (internal to tsdf/).

#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "multimesh/data/camera.h"
#include "multimesh/data/image.h"
#include "multimesh/data/pose.h"
#include "multimesh/tsdf/tsdf_volume.h"

namespace mm::tsdf::detail {

/// Inclusive box of leaf coordinates (leaf origin / 8).
struct LeafBox {
  std::array<int, 3> lo, hi;
};

/// Memory kept between frames, so that a frame neither allocates nor zeroes fresh pages.
struct BlockSearchScratch {
  std::vector<std::vector<LeafBox>> boxes_of_tile_row;
  std::vector<std::uint8_t> marks;
};

struct TouchedLeaves {
  std::vector<std::array<int, 3>> leaves;  ///< leaf coordinates, sorted by x, then y, then z
  std::size_t valid_pixels = 0;            ///< pixels with a depth in [min_depth, max_depth]
};

/// Every leaf holding a voxel centre that some pixel can update (in the pixel's tile's frustum,
/// within the truncation in depth of the tile's depths), found per tile of block_search_stride^2
/// pixels (see tsdf_volume.h). The order does not depend on the threads.
void find_touched_leaves(const DepthImage& depth, const PinholeCamera& camera,
                         const Pose& T_world_camera, const TsdfOptions& options,
                         BlockSearchScratch& scratch, TouchedLeaves& out);

}  // namespace mm::tsdf::detail
