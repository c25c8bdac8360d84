// Projective TSDF integration into OpenVDB leaves (tsdf_volume.h, docs/fusion.md).
//
// Per frame: (1) find the 8^3 blocks within the truncation band of the back-projected points,
// (2) allocate the missing ones serially in a fixed order, (3) update the voxels of each block in
// parallel, one task per block, writing the leaf buffers directly. A voxel is written by exactly
// one task with the same arithmetic whatever the thread count, so the grids are identical for any
// number of threads.

#include "multimesh/tsdf/tsdf_volume.h"

#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

#include "multimesh/tsdf/vdb_grids.h"

namespace mm::tsdf {
namespace {

using FloatLeaf = openvdb::FloatGrid::TreeType::LeafNodeType;
using ColorLeaf = openvdb::Vec3fGrid::TreeType::LeafNodeType;
constexpr int kLeafDim = int(FloatLeaf::DIM);       // 8
constexpr int kLeafLog2 = int(FloatLeaf::LOG2DIM);  // 3

/// Inclusive box of leaf coordinates (leaf origin / 8).
struct LeafBox {
  openvdb::Coord lo{std::numeric_limits<int>::max()};
  openvdb::Coord hi{std::numeric_limits<int>::min()};
  void expand(const LeafBox& b) {
    lo.minComponent(b.lo);
    hi.maxComponent(b.hi);
  }
  bool empty() const { return lo.x() > hi.x(); }
};

/// The leaves holding voxel centres within `band` (voxel units) of point q (voxel units) along
/// each axis: voxel i is in the band if q - band <= i <= q + band.
LeafBox leaves_around(const Eigen::Vector3f& q, float band) {
  LeafBox box;
  for (int a = 0; a < 3; ++a) {
    // Floor division by the leaf size (also for negative indices).
    box.lo[a] = int(std::floor(std::ceil(q[a] - band) / float(kLeafDim)));
    box.hi[a] = int(std::floor(std::floor(q[a] + band) / float(kLeafDim)));
  }
  return box;
}

/// Ray length per unit of z for each pixel, sqrt(1 + x^2 + y^2) at z = 1: converts a difference of
/// z-depths into a distance along the ray (as Open3D's depth_to_camera_distance_multiplier).
std::vector<float> ray_length_per_depth(const PinholeCamera& camera) {
  std::vector<float> m(std::size_t(camera.width) * camera.height);
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      const double x = (u - camera.cx) / camera.fx, y = (v - camera.cy) / camera.fy;
      m[std::size_t(v) * camera.width + u] = float(std::sqrt(1 + x * x + y * y));
    }
  }
  return m;
}

struct Block {
  FloatLeaf* distance;
  FloatLeaf* weight;
  ColorLeaf* color;
};

/// Everything the per-voxel update needs, in float, for one frame.
struct FrameView {
  const float* depth;
  const std::uint8_t* rgb;  // null without colour
  const float* ray_length;
  int width, height;
  float fx, fy, cx, cy;
  float min_depth, max_depth, truncation, voxel_size, max_weight;
  Weighting weighting;
  bool carve;
  // Camera-frame position of voxel index (0,0,0) and the camera-frame step per voxel index.
  Eigen::Vector3d origin_c;
  Eigen::Vector3f step_x, step_y, step_z;
};

/// Seed eq. (4)-(6): weighted running averages of the truncated distance and of the colour.
void update_block(const Block& block, const FrameView& f) {
  const openvdb::Coord o = block.weight->origin();
  const Eigen::Vector3f base = (f.origin_c + f.step_x.cast<double>() * o.x() +
                                f.step_y.cast<double>() * o.y() + f.step_z.cast<double>() * o.z())
                                   .cast<float>();
  float* dist = block.distance->buffer().data();
  float* wgt = block.weight->buffer().data();
  openvdb::Vec3f* col = f.rgb ? block.color->buffer().data() : nullptr;
  auto& mask = block.weight->getValueMask();
  const float u_max = float(f.width) - 0.5f, v_max = float(f.height) - 0.5f;
  const float inv_trunc_minus_voxel = 1.0f / (f.truncation - f.voxel_size);
  for (int i = 0; i < kLeafDim; ++i) {
    for (int j = 0; j < kLeafDim; ++j) {
      const Eigen::Vector3f row = base + f.step_x * float(i) + f.step_y * float(j);
      const int n0 = (i << (2 * kLeafLog2)) | (j << kLeafLog2);
      // The projection of the 8 voxels of this column first, in a branch-free loop the compiler
      // vectorises; each lane does the same float operations as the scalar code would.
      float pz[kLeafDim], pu[kLeafDim], pv[kLeafDim];
      for (int k = 0; k < kLeafDim; ++k) {
        const float x = row.x() + f.step_z.x() * float(k);
        const float y = row.y() + f.step_z.y() * float(k);
        const float z = row.z() + f.step_z.z() * float(k);
        const float inv_z = 1.0f / z;
        pz[k] = z;
        pu[k] = f.fx * x * inv_z + f.cx;
        pv[k] = f.fy * y * inv_z + f.cy;
      }
      for (int k = 0; k < kLeafDim; ++k) {
        const float z = pz[k], u = pu[k], v = pv[k];
        if (z <= 0) continue;
        if (!(u >= -0.5f && v >= -0.5f && u < u_max && v < v_max)) continue;
        const std::size_t pixel = std::size_t(int(v + 0.5f)) * f.width + std::size_t(int(u + 0.5f));
        const float d = f.depth[pixel];
        if (!(d >= f.min_depth && d <= f.max_depth)) continue;
        const float sdf = (d - z) * f.ray_length[pixel];
        if (sdf < -f.truncation || (sdf > f.truncation && !f.carve)) continue;
        float w = 1.0f;
        if (f.weighting == Weighting::kInverseSquareDepth) {
          w = 1.0f / (d * d);
          // Voxblox's drop-off behind the surface: full weight down to -voxel, 0 at -truncation.
          if (sdf < -f.voxel_size) w *= (f.truncation + sdf) * inv_trunc_minus_voxel;
          if (!(w > 0)) continue;
        }
        const int n = n0 | k;
        const float w_old = wgt[n];
        const float w_sum = w_old + w;
        const float tsdf = std::min(sdf, f.truncation);
        dist[n] = (dist[n] * w_old + tsdf * w) / w_sum;
        if (col) {
          const std::uint8_t* c = f.rgb + 3 * pixel;
          const openvdb::Vec3f rgb(c[0], c[1], c[2]);
          col[n] = (col[n] * w_old + rgb * w) / w_sum;
        }
        wgt[n] = std::min(w_sum, f.max_weight);
        mask.setOn(n);
      }
    }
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

TsdfVolume::TsdfVolume(const TsdfOptions& options) : options_(options), grids_(new Grids) {
  if (!(options.voxel_size > 0) || !(options.truncation > options.voxel_size)) {
    throw std::invalid_argument("TSDF: need voxel_size > 0 and truncation > voxel_size");
  }
  if (!(options.min_depth >= 0) || !(options.max_depth > options.min_depth)) {
    throw std::invalid_argument("TSDF: need 0 <= min_depth < max_depth");
  }
  if (!(options.max_weight > 0) || options.block_search_stride < 1) {
    throw std::invalid_argument("TSDF: need max_weight > 0 and block_search_stride >= 1");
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
  if (!camera.valid() || depth.width != camera.width || depth.height != camera.height) {
    throw std::invalid_argument("TSDF: the depth image does not have the camera's size");
  }
  const ColorImage* color = options_.integrate_color ? color_or_null : nullptr;
  if (color && (color->width != camera.width || color->height != camera.height)) {
    throw std::invalid_argument("TSDF: the colour image does not have the camera's size");
  }
  IntegrationStats stats;
  const float voxel = float(options_.voxel_size);
  const float band = float(options_.truncation / options_.voxel_size);
  const float min_depth = float(options_.min_depth), max_depth = float(options_.max_depth);

  // (1) Blocks within the band of the points, searched on every `stride`-th pixel.
  const int stride = options_.block_search_stride;
  const int cols = (camera.width + stride - 1) / stride,
            rows = (camera.height + stride - 1) / stride;
  const Eigen::Matrix3f R_wc = T_world_camera.linear().cast<float>();
  const Eigen::Vector3f t_wc = T_world_camera.translation().cast<float>();
  // Scratch kept between frames (no page faults or zeroing of fresh memory per frame).
  std::vector<openvdb::CoordBBox>& boxes = grids_->scratch_boxes;
  boxes.resize(std::size_t(cols) * rows);
  // Per-column and per-row factors of the back-projection, the same float((u - cx) / fx) the
  // per-pixel expression gave, computed once per frame instead of two double divisions per pixel.
  std::vector<float> x_of_col(static_cast<std::size_t>(cols)),
      y_of_row(static_cast<std::size_t>(rows));
  for (int col = 0; col < cols; ++col) {
    x_of_col[std::size_t(col)] = float((col * stride - camera.cx) / camera.fx);
  }
  for (int row = 0; row < rows; ++row) {
    y_of_row[std::size_t(row)] = float((row * stride - camera.cy) / camera.fy);
  }
  struct Reduced {
    LeafBox bounds;
    std::size_t valid = 0;
  };
  const Reduced reduced = tbb::parallel_reduce(
      tbb::blocked_range<int>(0, rows), Reduced{},
      [&](const tbb::blocked_range<int>& r, Reduced acc) {
        for (int row = r.begin(); row < r.end(); ++row) {
          const int v = row * stride;
          const float y = y_of_row[std::size_t(row)];
          const float* depth_row = depth.data.data() + std::size_t(v) * camera.width;
          openvdb::CoordBBox* box_row = boxes.data() + std::size_t(row) * cols;
          for (int col = 0; col < cols; ++col) {
            openvdb::CoordBBox& box = box_row[col];
            const float d = depth_row[col * stride];
            if (!(d >= min_depth && d <= max_depth)) {
              box = openvdb::CoordBBox();  // empty
              continue;
            }
            ++acc.valid;
            const Eigen::Vector3f p_c(x_of_col[std::size_t(col)] * d, y * d, d);
            const LeafBox b = leaves_around((R_wc * p_c + t_wc) / voxel, band);
            box = openvdb::CoordBBox(b.lo, b.hi);
            acc.bounds.expand(b);
          }
        }
        return acc;
      },
      [](Reduced a, const Reduced& b) {
        a.bounds.expand(b.bounds);
        a.valid += b.valid;
        return a;
      });
  stats.valid_pixels = reduced.valid;
  if (reduced.bounds.empty()) return stats;

  // Mark the blocks in a dense byte map over the frame's bounds, then read it in x, y, z order:
  // a fixed, sorted order, whatever the threads did.
  const openvdb::Coord lo = reduced.bounds.lo;
  const openvdb::Coord extent = reduced.bounds.hi - lo + openvdb::Coord(1);
  const std::size_t cells = std::size_t(extent.x()) * extent.y() * extent.z();
  std::vector<openvdb::Coord> touched;
  auto cell_of = [&](int x, int y, int z) {
    return (std::size_t(x - lo.x()) * extent.y() + (y - lo.y())) * extent.z() + (z - lo.z());
  };
  std::vector<std::uint8_t>& marks = grids_->scratch_marks;
  if (marks.size() < cells) marks.resize(cells);
  std::fill(marks.begin(), marks.begin() + std::ptrdiff_t(cells), std::uint8_t(0));
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, boxes.size(), 4096), [&](const auto& r) {
    const openvdb::CoordBBox* last = nullptr;
    for (std::size_t i = r.begin(); i < r.end(); ++i) {
      const openvdb::CoordBBox& b = boxes[i];
      if (b.empty()) continue;
      if (last && *last == b) continue;  // most neighbours repeat
      last = &b;
      for (int x = b.min().x(); x <= b.max().x(); ++x) {
        for (int y = b.min().y(); y <= b.max().y(); ++y) {
          for (int z = b.min().z(); z <= b.max().z(); ++z) {
            // Several tasks may mark the same cell, all with 1: a relaxed atomic store.
            __atomic_store_n(&marks[cell_of(x, y, z)], std::uint8_t(1), __ATOMIC_RELAXED);
          }
        }
      }
    }
  });
  for (int x = 0; x < extent.x(); ++x) {
    for (int y = 0; y < extent.y(); ++y) {
      for (int z = 0; z < extent.z(); ++z) {
        if (marks[(std::size_t(x) * extent.y() + y) * extent.z() + z]) {
          touched.emplace_back((lo.x() + x) * kLeafDim, (lo.y() + y) * kLeafDim,
                               (lo.z() + z) * kLeafDim);
        }
      }
    }
  }

  // (2) Look up the existing leaves in parallel (read-only probes of trees nobody modifies
  // meanwhile), then allocate the missing ones serially, in that order: the trees' layout does not
  // depend on the threads. The three trees always hold the same leaves (they are created together).
  std::vector<Block> blocks(touched.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, touched.size(), 64), [&](const auto& r) {
    openvdb::FloatGrid::ConstAccessor dist_acc = grids_->distance->getConstAccessor();
    openvdb::FloatGrid::ConstAccessor weight_acc = grids_->weight->getConstAccessor();
    openvdb::Vec3fGrid::ConstAccessor color_acc = grids_->color->getConstAccessor();
    for (std::size_t b = r.begin(); b < r.end(); ++b) {
      blocks[b] = {const_cast<FloatLeaf*>(dist_acc.probeConstLeaf(touched[b])),
                   const_cast<FloatLeaf*>(weight_acc.probeConstLeaf(touched[b])),
                   const_cast<ColorLeaf*>(color_acc.probeConstLeaf(touched[b]))};
    }
  });
  {
    openvdb::FloatGrid::Accessor dist_acc = grids_->distance->getAccessor();
    openvdb::FloatGrid::Accessor weight_acc = grids_->weight->getAccessor();
    openvdb::Vec3fGrid::Accessor color_acc = grids_->color->getAccessor();
    for (std::size_t b = 0; b < touched.size(); ++b) {
      Block& block = blocks[b];
      if (block.weight && block.distance && block.color) continue;
      if (!block.weight) {
        block.weight = weight_acc.touchLeaf(touched[b]);
        ++stats.blocks_created;
      }
      if (!block.distance) block.distance = dist_acc.touchLeaf(touched[b]);
      if (!block.color) block.color = color_acc.touchLeaf(touched[b]);
    }
  }
  stats.blocks_touched = blocks.size();

  // (3) Update each block in its own task.
  std::vector<float>& ray_length = grids_->ray_length;
  const PinholeCamera& cached = grids_->ray_length_camera;
  if (ray_length.size() != std::size_t(camera.width) * camera.height || cached.fx != camera.fx ||
      cached.fy != camera.fy || cached.cx != camera.cx || cached.cy != camera.cy) {
    ray_length = ray_length_per_depth(camera);
    grids_->ray_length_camera = camera;
  }
  const Pose T_camera_world = T_world_camera.inverse();
  const Eigen::Matrix3d R_cw = T_camera_world.linear();
  FrameView f;
  f.depth = depth.data.data();
  f.rgb = color ? color->data.data() : nullptr;
  f.ray_length = ray_length.data();
  f.width = camera.width;
  f.height = camera.height;
  f.fx = float(camera.fx);
  f.fy = float(camera.fy);
  f.cx = float(camera.cx);
  f.cy = float(camera.cy);
  f.min_depth = min_depth;
  f.max_depth = max_depth;
  f.truncation = float(options_.truncation);
  f.voxel_size = voxel;
  f.max_weight = float(options_.max_weight);
  f.weighting = options_.weighting;
  f.carve = options_.carve_free_space;
  f.origin_c = T_camera_world.translation();
  f.step_x = (R_cw.col(0) * options_.voxel_size).cast<float>();
  f.step_y = (R_cw.col(1) * options_.voxel_size).cast<float>();
  f.step_z = (R_cw.col(2) * options_.voxel_size).cast<float>();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, blocks.size(), 8), [&](const auto& r) {
    for (std::size_t b = r.begin(); b < r.end(); ++b) update_block(blocks[b], f);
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
