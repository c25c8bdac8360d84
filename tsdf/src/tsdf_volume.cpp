// Projective TSDF integration into OpenVDB leaves (tsdf_volume.h, docs/fusion.md).
//
// Per frame, on every k-th pixel where a voxel spans many (pixel_step.cpp): (1) find the 8^3
// blocks within the truncation band of the measured points (block_search.cpp) and, beside that,
// the measurement plane of every pixel (pixel_planes.cpp) and the band behind it
// (surface_extent.cpp), (2) make the missing blocks in parallel and add them to the trees
// serially, (3) update the voxels of each
// block in parallel, one task per block, writing the leaf buffers directly (voxel_update.cpp). A
// voxel is written by exactly one task with the same arithmetic whatever the thread count, so the
// grids are identical for any number of threads.

#include "multimesh/tsdf/tsdf_volume.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

#include <array>
#include <cassert>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "block_search.h"
#include "multimesh/tsdf/vdb_grids.h"
#include "pixel_planes.h"
#include "pixel_step.h"
#include "surface_extent.h"
#include "voxel_update.h"

namespace mm::tsdf {
namespace {

using FloatLeaf = openvdb::FloatGrid::TreeType::LeafNodeType;
using ColorLeaf = openvdb::Vec3fGrid::TreeType::LeafNodeType;
constexpr int kLeafDim = int(FloatLeaf::DIM);  // 8

struct Block {
  FloatLeaf* distance;
  FloatLeaf* weight;
  ColorLeaf* color;
};

/// Adds the leaves made for blocks[missing[...]] (member `leaf` of Block) to `grid`, in order.
template <typename Grid, typename Leaf>
void add_leaves(Grid& grid, const std::vector<Block>& blocks,
                const std::vector<std::size_t>& missing, Leaf* Block::*leaf) {
  typename Grid::Accessor acc = grid.getAccessor();
  for (const std::size_t b : missing) acc.addLeaf(blocks[b].*leaf);
}

/// (2) The leaves of the touched blocks: existing ones looked up in parallel (read-only probes of
/// trees nobody modifies meanwhile). Missing ones are then made in parallel, which is most of the
/// cost (fresh heap pages: faults are slow on this machine, 0.4 ms a frame done serially on
/// sevenscenes), and added to the trees in the search's order, one task per tree. A tree's layout
/// depends only on which leaves it holds, not on the order they came in, so it is the same whatever
/// the threads did. The three trees always hold the same leaves (they are created together).
void find_blocks(TsdfVolume::Grids& grids, const std::vector<std::array<int, 3>>& leaves,
                 std::vector<Block>& blocks, std::vector<std::size_t>& missing,
                 IntegrationStats& stats) {
  auto origin = [&](std::size_t b) {
    return openvdb::Coord(leaves[b][0] * kLeafDim, leaves[b][1] * kLeafDim,
                          leaves[b][2] * kLeafDim);
  };
  blocks.resize(leaves.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.size(), 64), [&](const auto& r) {
    openvdb::FloatGrid::ConstAccessor dist_acc = grids.distance->getConstAccessor();
    openvdb::FloatGrid::ConstAccessor weight_acc = grids.weight->getConstAccessor();
    openvdb::Vec3fGrid::ConstAccessor color_acc = grids.color->getConstAccessor();
    for (std::size_t b = r.begin(); b < r.end(); ++b) {
      const openvdb::Coord o = origin(b);
      blocks[b] = {const_cast<FloatLeaf*>(dist_acc.probeConstLeaf(o)),
                   const_cast<FloatLeaf*>(weight_acc.probeConstLeaf(o)),
                   const_cast<ColorLeaf*>(color_acc.probeConstLeaf(o))};
    }
  });
  stats.blocks_touched = blocks.size();
  missing.clear();
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    if (blocks[b].weight) continue;
    assert(!blocks[b].distance && !blocks[b].color);
    missing.push_back(b);
  }
  stats.blocks_created = missing.size();
  if (missing.empty()) return;
  // The trees hold no tiles, so a missing leaf's voxels have the background value and are off.
  const float distance_background = grids.distance->background();
  const float weight_background = grids.weight->background();
  const openvdb::Vec3f color_background = grids.color->background();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, missing.size(), 4), [&](const auto& r) {
    for (std::size_t m = r.begin(); m < r.end(); ++m) {
      Block& block = blocks[missing[m]];
      const openvdb::Coord o = origin(missing[m]);
      block.distance = new FloatLeaf(o, distance_background);
      block.weight = new FloatLeaf(o, weight_background);
      block.color = new ColorLeaf(o, color_background);
    }
  });
  // One task per tree (trees share nothing): adding leaves also makes the internal nodes above
  // them, whose fresh pages cost as much again in the first frames.
  tbb::parallel_invoke([&] { add_leaves(*grids.distance, blocks, missing, &Block::distance); },
                       [&] { add_leaves(*grids.weight, blocks, missing, &Block::weight); },
                       [&] { add_leaves(*grids.color, blocks, missing, &Block::color); });
}

detail::FrameKernel frame_kernel(const TsdfOptions& options, const detail::PixelPlanes& planes,
                                 const float* neg_behind_limit, const DepthImage& depth,
                                 const ColorImage* color, const PinholeCamera& camera,
                                 const Pose& T_world_camera) {
  detail::FrameKernel f;
  f.planes = &planes;
  f.depth = depth.data.data();
  f.noise_share = planes.noise_share.data();
  f.rgb = color ? color->data.data() : nullptr;
  f.width = camera.width;
  f.height = camera.height;
  f.fx = float(camera.fx);
  f.fy = float(camera.fy);
  f.cx = float(camera.cx);
  f.cy = float(camera.cy);
  f.truncation = float(options.truncation);
  f.voxel_size = float(options.voxel_size);
  f.max_weight = float(options.max_weight);
  f.carve = options.carve_free_space;
  f.point_to_plane = options.distance == Distance::kPointToPlane;
  f.grazing_weight = f.point_to_plane && options.grazing_weight;
  f.inverse_square = options.weighting == Weighting::kInverseSquareDepth;
  f.neg_behind_limit = neg_behind_limit;
  f.tile_cols = planes.tile_cols;
  const Pose T_camera_world = T_world_camera.inverse();
  const Eigen::Matrix3d step = T_camera_world.linear() * options.voxel_size;
  for (int c = 0; c < 3; ++c) {
    f.origin_c[c] = T_camera_world.translation()[c];
    f.step_x[c] = float(step(c, 0));
    f.step_y[c] = float(step(c, 1));
    f.step_z[c] = float(step(c, 2));
  }
  detail::finish_frame_kernel(f);
  return f;
}

/// (3) One block: the kernel updates the weight leaf's mask; the other two trees get the same.
void update_block(const Block& block, const detail::FrameKernel& f, bool simd) {
  const openvdb::Coord o = block.weight->origin();
  auto& mask = block.weight->getValueMask();
  detail::BlockBuffers buffers{block.distance->buffer().data(),
                               block.weight->buffer().data(),
                               f.rgb ? &block.color->buffer().data()->x() : nullptr,
                               &mask.template getWord<std::uint64_t>(0),
                               {o.x(), o.y(), o.z()}};
  if (simd) {
    detail::update_block_avx2(buffers, f);
  } else {
    detail::update_block_scalar(buffers, f);
  }
  block.distance->setValueMask(mask);
  block.color->setValueMask(mask);
}

std::uint64_t mix(std::uint64_t h, std::uint64_t x) {
  h ^= x + 0x9E3779B97F4A7C15ull + (h << 6) + (h >> 2);
  return h;
}

template <typename T>
std::uint64_t bits_of(const T& value) {
  std::uint64_t h = 0;
  const auto* bytes = reinterpret_cast<const unsigned char*>(&value);
  for (std::size_t i = 0; i < sizeof(T); ++i) h = mix(h, bytes[i]);
  return h;
}

}  // namespace

struct TsdfVolume::Scratch {
  detail::BlockSearchScratch search;
  detail::TouchedLeaves touched;
  detail::PixelPlanes planes;
  detail::ExtentScratch extent;
  std::vector<float> neg_behind_limit;  ///< per extent tile (surface_extent.h)
  std::vector<Block> blocks;
  std::vector<std::size_t> missing_blocks;  ///< indices in `blocks` of leaves made this frame
  DepthImage kept_depth;                    ///< the pixels kept with a pixel step above 1
  ColorImage kept_color;
};

TsdfVolume::TsdfVolume(const TsdfOptions& options)
    : options_(options), grids_(new Grids), scratch_(new Scratch) {
  if (!(options.voxel_size > 0) || !(options.truncation > options.voxel_size)) {
    throw std::invalid_argument("TSDF: need voxel_size > 0 and truncation > voxel_size");
  }
  if (!(options.min_depth >= 0) || !(options.max_depth > options.min_depth)) {
    throw std::invalid_argument("TSDF: need 0 <= min_depth < max_depth");
  }
  if (!(options.max_weight > 0) || options.block_search_stride < 1 ||
      options.block_search_stride > 16) {
    throw std::invalid_argument("TSDF: need max_weight > 0 and 1 <= block_search_stride <= 16");
  }
  if (!(options.min_behind_band_voxels >= 0)) {
    throw std::invalid_argument("TSDF: need min_behind_band_voxels >= 0");
  }
  if (options.pixel_step < 0 || options.pixel_step > detail::kMaxPixelStep) {
    throw std::invalid_argument("TSDF: need 0 <= pixel_step <= 8");
  }
  openvdb::initialize();
  const auto transform = openvdb::math::Transform::createLinearTransform(options.voxel_size);
  grids_->distance = openvdb::FloatGrid::create(float(options.truncation));
  grids_->weight = openvdb::FloatGrid::create(0.0f);
  grids_->color = openvdb::Vec3fGrid::create(openvdb::Vec3f(0.0f));
  grids_->distance->setName("distance");
  grids_->weight->setName("weight");
  grids_->color->setName("color");
  for (openvdb::GridBase* g : {static_cast<openvdb::GridBase*>(grids_->distance.get()),
                               static_cast<openvdb::GridBase*>(grids_->weight.get()),
                               static_cast<openvdb::GridBase*>(grids_->color.get())}) {
    g->setTransform(transform->copy());
  }
  grids_->distance->setGridClass(openvdb::GRID_LEVEL_SET);
}

TsdfVolume::~TsdfVolume() = default;
TsdfVolume::TsdfVolume(TsdfVolume&&) noexcept = default;
TsdfVolume& TsdfVolume::operator=(TsdfVolume&&) noexcept = default;

const TsdfOptions& TsdfVolume::options() const { return options_; }

IntegrationStats TsdfVolume::integrate(const DepthImage& depth, const ColorImage* color_or_null,
                                       const PinholeCamera& camera, const Pose& T_world_camera) {
  if (!camera.valid() || !std::isfinite(camera.fx) || !std::isfinite(camera.fy) ||
      !std::isfinite(camera.cx) || !std::isfinite(camera.cy) || depth.width != camera.width ||
      depth.height != camera.height) {
    throw std::invalid_argument("TSDF: the depth image does not have the camera's size");
  }
  if (!T_world_camera.matrix().allFinite()) {
    throw std::invalid_argument("TSDF: the camera pose is not finite");
  }
  const ColorImage* color = options_.integrate_color ? color_or_null : nullptr;
  if (color && (color->width != camera.width || color->height != camera.height)) {
    throw std::invalid_argument("TSDF: the colour image does not have the camera's size");
  }
  Scratch& scratch = *scratch_;
  const int k = detail::pixel_step(options_, camera);
  if (k == 1) return integrate_pixels(depth, color, camera, T_world_camera);
  keep_every_kth_pixel(depth, k, scratch.kept_depth);
  if (color) keep_every_kth_pixel(*color, k, scratch.kept_color);
  return integrate_pixels(scratch.kept_depth, color ? &scratch.kept_color : nullptr,
                          camera.every_kth_pixel(k), T_world_camera);
}

IntegrationStats TsdfVolume::integrate_pixels(const DepthImage& depth, const ColorImage* color,
                                              const PinholeCamera& camera,
                                              const Pose& T_world_camera) {
  IntegrationStats stats;
  Scratch& scratch = *scratch_;
  // (1, 2) The touched blocks and their leaves (from the depth and the pose), and beside them
  // the plane each pixel's measurements are taken against and how deep behind its surface it may
  // update (from the depth alone): neither reads the other's results, and running them side by
  // side lets one chain's threads fill the other's serial ends.
  tbb::parallel_invoke(
      [&] {
        detail::find_touched_leaves(depth, camera, T_world_camera, options_, scratch.search,
                                    scratch.touched);
        find_blocks(*grids_, scratch.touched.leaves, scratch.blocks, scratch.missing_blocks, stats);
      },
      [&] {
        detail::compute_pixel_planes(depth, camera, options_, scratch.planes);
        if (options_.bound_behind_band) {
          detail::compute_behind_limits(scratch.planes, camera, options_, scratch.extent,
                                        scratch.neg_behind_limit);
        }
      });
  stats.valid_pixels = scratch.touched.valid_pixels;
  if (scratch.blocks.empty()) return stats;
  // (3) Update each block in its own task.
  const detail::FrameKernel f =
      frame_kernel(options_, scratch.planes,
                   options_.bound_behind_band ? scratch.neg_behind_limit.data() : nullptr, depth,
                   color, camera, T_world_camera);
  const bool simd = options_.use_simd && detail::cpu_has_avx2();
  std::vector<Block>& blocks = scratch.blocks;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, blocks.size(), 8), [&](const auto& r) {
    for (std::size_t b = r.begin(); b < r.end(); ++b) update_block(blocks[b], f, simd);
  });
  return stats;
}

std::size_t TsdfVolume::active_voxels() const {
  return std::size_t(grids_->weight->tree().activeVoxelCount());
}

std::size_t TsdfVolume::blocks() const { return std::size_t(grids_->weight->tree().leafCount()); }

std::size_t TsdfVolume::memory_bytes() const {
  return std::size_t(grids_->distance->tree().memUsage() + grids_->weight->tree().memUsage() +
                     grids_->color->tree().memUsage());
}

Voxel TsdfVolume::voxel(const Eigen::Vector3i& index) const {
  const openvdb::Coord ijk(index.x(), index.y(), index.z());
  Voxel v;
  if (!grids_->weight->tree().isValueOn(ijk)) return v;
  v.distance = grids_->distance->tree().getValue(ijk);
  v.weight = grids_->weight->tree().getValue(ijk);
  const openvdb::Vec3f c = grids_->color->tree().getValue(ijk);
  v.color = Eigen::Vector3f(c.x(), c.y(), c.z());
  return v;
}

std::uint64_t TsdfVolume::content_hash() const {
  // Leaves in the trees' own (sorted) order; values of inactive voxels are included too, since
  // they must also be identical.
  std::uint64_t h = 0;
  auto d_leaf = grids_->distance->tree().cbeginLeaf();
  auto c_leaf = grids_->color->tree().cbeginLeaf();
  for (auto w_leaf = grids_->weight->tree().cbeginLeaf(); w_leaf; ++w_leaf, ++d_leaf, ++c_leaf) {
    h = mix(h, bits_of(w_leaf->origin()));
    h = mix(h, bits_of(d_leaf->origin()));
    h = mix(h, bits_of(c_leaf->origin()));
    for (openvdb::Index n = 0; n < FloatLeaf::SIZE; ++n) {
      h = mix(h, w_leaf->isValueOn(n) | (d_leaf->isValueOn(n) << 1) | (c_leaf->isValueOn(n) << 2));
      h = mix(h, bits_of(w_leaf->getValue(n)));
      h = mix(h, bits_of(d_leaf->getValue(n)));
      h = mix(h, bits_of(c_leaf->getValue(n)));
    }
  }
  return h;
}

}  // namespace mm::tsdf
