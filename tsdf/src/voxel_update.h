#pragma once
// The per-voxel update of one 8^3 block (internal to tsdf/): project each voxel centre to its
// nearest pixel, measure its distance to that pixel's plane (pixel_planes.h), and fold it into the
// running averages of seed eq. (4)-(6). Two implementations with the same float operations in the
// same order: a scalar one, and an AVX2 one that does a column of 8 voxels (one leaf row along z)
// per instruction; both give bit-identical grids (tsdf/CMakeLists.txt turns off FMA contraction).

#include <Eigen/Core>
#include <cstdint>

#include "pixel_planes.h"

namespace mm::tsdf::detail {

/// Raw buffers of one leaf in the three trees (OpenVDB's layout: voxel n = x << 6 | y << 3 | z).
struct BlockBuffers {
  float* distance;
  float* weight;
  float* color;           ///< 3 floats per voxel, or null without colour
  std::uint64_t* active;  ///< the weight leaf's 8-word value mask: observed voxels are set on
  int origin[3];          ///< index of voxel 0
};

/// Everything the update needs from one frame, in float.
struct FrameKernel {
  const PixelPlanes* planes;
  const float* depth;        ///< the frame's depth image (for the 1 / z^2 weight)
  const float* noise_share;  ///< per pixel, PixelPlanes::noise_share (for the grazing factor)
  const std::uint8_t* rgb;   ///< null without colour
  int width, height;
  float fx, fy, cx, cy;
  float truncation, voxel_size, max_weight;
  bool carve;           ///< also update voxels in front of the band (to +truncation)
  bool point_to_plane;  ///< the distance is the along-ray distance times the plane's cosine
  bool grazing_weight;  ///< weight times grazing_factor (voxel_update.cpp)
  bool inverse_square;  ///< weight times 1 / depth^2, and Voxblox's drop-off behind the surface
  double origin_c[3];   ///< camera-frame position of voxel index (0, 0, 0)
  float step_x[3], step_y[3], step_z[3];  ///< camera-frame step per voxel index
  float z_steps[3][8];                    ///< step_z * k for k = 0..7, per component
  /// Per tile of kExtentTile^2 pixels, minus the deepest distance behind the surface a pixel of
  /// the tile may update (surface_extent.h); null: the truncation.
  const float* neg_behind_limit;
  int tile_cols;
};

/// Fills the z_steps table from step_z.
void finish_frame_kernel(FrameKernel& f);

void update_block_scalar(const BlockBuffers& block, const FrameKernel& f);
void update_block_avx2(const BlockBuffers& block, const FrameKernel& f);

/// Whether this CPU runs the AVX2 kernel.
bool cpu_has_avx2();

}  // namespace mm::tsdf::detail
