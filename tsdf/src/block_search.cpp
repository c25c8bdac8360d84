// Which blocks a depth frame touches (block_search.h).
//
// The image is cut into tiles of s x s pixels (s = block_search_stride). The voxel centres a
// tile's pixels can update lie in the tile's frustum (each voxel is measured against the pixel it
// projects to), and between depths z_min - truncation and z_max + truncation of its pixels (the
// band is along the ray, and a ray is at least as long as its depth). So a tile whose depths
// span at most two truncations is one segment of its centre ray over that depth range, widened by
// the frustum's half diagonal at the far end; a tile across an occluding edge gives one such
// segment per cluster of depths (no gap of more than two truncations inside a cluster). Each
// segment is cut into pieces of at most two leaves, and each piece's box of leaves is marked.
// Earlier, each tile's box was grown by the truncation along every world axis: 899 blocks per
// frame on sevenscenes (first 200 frames, 4-pixel tiles), 41 % of them without one voxel in the
// band; now 705 with 4-pixel tiles and 781 with the default 8, for the same updated voxels.
// Every pixel is covered; the leaves are marked in a byte map over the frame's bounds and read in
// x, y, z order.

#include "block_search.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "avx2_clones.h"
#include "depth_range.h"

namespace mm::tsdf::detail {
namespace {

constexpr int kLeafDim = 8;
constexpr int kMaxTile = 16;  ///< largest block_search_stride
constexpr int kMaxBins = 64;  ///< depth bins of push_clusters (bits of one word)

/// Floor division by the leaf size, also for negative indices.
int leaf_of(int voxel) {
  return voxel >= 0 ? voxel / kLeafDim : -((-voxel + kLeafDim - 1) / kLeafDim);
}

/// floor and ceil through the integer conversion (std::floor is a library call on baseline
/// x86-64, and this runs for every tile).
int floor_int(float x) {
  const int i = int(x);
  return i - (float(i) > x);
}
int ceil_int(float x) {
  const int i = int(x);
  return i + (float(i) < x);
}

/// The leaves holding voxel centres i with lo <= i <= hi on each axis (voxel units).
LeafBox leaves_between(const float lo[3], const float hi[3]) {
  LeafBox box;
  for (int a = 0; a < 3; ++a) {
    box.lo[a] = leaf_of(ceil_int(lo[a]));
    box.hi[a] = leaf_of(floor_int(hi[a]));
  }
  return box;
}

void expand(LeafBox& bounds, const LeafBox& b) {
  for (int a = 0; a < 3; ++a) {
    bounds.lo[a] = std::min(bounds.lo[a], b.lo[a]);
    bounds.hi[a] = std::max(bounds.hi[a], b.hi[a]);
  }
}

/// Camera ray (x, y, 1) at depth z to world voxel units.
struct ToVoxels {
  float r[3][3], t[3];
  void point(float x, float y, float z, float q[3]) const {
    for (int a = 0; a < 3; ++a) q[a] = (r[a][0] * x + r[a][1] * y + r[a][2]) * z + t[a];
  }
};

struct TileRowResult {
  LeafBox bounds{{std::numeric_limits<int>::max(), std::numeric_limits<int>::max(),
                  std::numeric_limits<int>::max()},
                 {std::numeric_limits<int>::min(), std::numeric_limits<int>::min(),
                  std::numeric_limits<int>::min()}};
  std::size_t valid = 0;
};

struct SearchFrame {
  const DepthImage* depth;
  const PinholeCamera* camera;
  ToVoxels to_voxels;
  const float* x_of_col;
  const float* y_of_row;
  float min_depth, max_depth, truncation, voxel;
  int stride;
};

void push_box(std::vector<LeafBox>& boxes, TileRowResult& result, const LeafBox& b) {
  if (!boxes.empty()) {
    const LeafBox& last = boxes.back();
    bool same = true;
    for (int a = 0; a < 3; ++a) same = same && last.lo[a] == b.lo[a] && last.hi[a] == b.hi[a];
    if (same) return;  // neighbouring tiles mostly repeat
  }
  boxes.push_back(b);
  expand(result.bounds, b);
}

/// Per image column, the depth range and count of valid pixels over rows [v0, v1): one pass the
/// compiler vectorises.
MM_AVX2_CLONES void column_ranges(const SearchFrame& f, int v0, int v1, float* z_min, float* z_max,
                                  float* count) {
  const int w = f.camera->width;
  const float lo = f.min_depth, hi = f.max_depth, none = std::numeric_limits<float>::max();
  for (int u = 0; u < w; ++u) {
    z_min[u] = none;
    z_max[u] = 0;
    count[u] = 0;
  }
  for (int v = v0; v < v1; ++v) {
    const float* row = f.depth->data.data() + std::size_t(v) * std::size_t(w);
    for (int u = 0; u < w; ++u) {
      const float d = row[u];
      const bool ok = (d >= lo) & (d <= hi);
      z_min[u] = std::min(z_min[u], ok ? d : none);
      z_max[u] = std::max(z_max[u], ok ? d : 0.0f);
      count[u] += ok ? 1.0f : 0.0f;
    }
  }
}

/// The leaves holding voxel centres within `radius` * z_far (metres per unit depth) of camera ray
/// (x, y, 1) between depths z_near and z_far: the segment is cut into pieces of at most two
/// leaves, so that the boxes of a long oblique segment stay close to it.
void push_segment(const SearchFrame& f, float x, float y, float z_near, float z_far, float radius,
                  std::vector<LeafBox>& boxes, TileRowResult& result) {
  const float length = (z_far - z_near) * std::sqrt(x * x + y * y + 1.0f) / f.voxel;
  const int pieces = std::max(1, ceil_int(length / (2 * kLeafDim)));
  const float r = radius * z_far / f.voxel;
  float a[3];
  f.to_voxels.point(x, y, z_near, a);
  for (int k = 1; k <= pieces; ++k) {
    float b[3], lo[3], hi[3];
    f.to_voxels.point(x, y, z_near + (z_far - z_near) * float(k) / float(pieces), b);
    for (int i = 0; i < 3; ++i) {
      lo[i] = std::min(a[i], b[i]) - r;
      hi[i] = std::max(a[i], b[i]) + r;
      a[i] = b[i];
    }
    push_box(boxes, result, leaves_between(lo, hi));
  }
}

/// push_clusters by sorting the tile's depths, for depth ranges too long for its bins.
void push_sorted_clusters(const SearchFrame& f, int u0, int v0, int u1, int v1, float xc, float yc,
                          float radius, std::vector<LeafBox>& boxes, TileRowResult& result) {
  const float t = f.truncation;
  float z[kMaxTile * kMaxTile];
  int n = 0;
  for (int v = v0; v < v1; ++v) {
    const float* row = f.depth->data.data() + std::size_t(v) * std::size_t(f.camera->width);
    for (int u = u0; u < u1; ++u) {
      const float d = row[u];
      if (d >= f.min_depth && d <= f.max_depth) z[n++] = d;
    }
  }
  std::sort(z, z + n);
  int first = 0;
  for (int k = 1; k <= n; ++k) {
    if (k == n || z[k] - z[k - 1] > 2 * t) {
      push_segment(f, xc, yc, z[first] - t, z[k - 1] + t, radius, boxes, result);
      first = k;
    }
  }
}

/// Depths of tile [u0, u1) x [v0, v1) more than 2 truncations apart (an occluding edge): one
/// segment per cluster of depths with no larger gap, since their bands do not overlap. Without
/// sorting (a sort per such tile was 6 % of a frame): the depths fall into bins 2 truncations wide
/// from z_min; two depths in one bin are less than that apart, so a gap larger than 2 truncations
/// lies between one occupied bin's largest depth and the next occupied bin's smallest, and the
/// clusters are those of the sort.
void push_clusters(const SearchFrame& f, int u0, int v0, int u1, int v1, float z_min, float z_max,
                   float xc, float yc, float radius, std::vector<LeafBox>& boxes,
                   TileRowResult& result) {
  const float gap = 2 * f.truncation;
  const int bins = int((z_max - z_min) / gap) + 1;
  if (bins > kMaxBins) {
    push_sorted_clusters(f, u0, v0, u1, v1, xc, yc, radius, boxes, result);
    return;
  }
  float lo[kMaxBins], hi[kMaxBins];
  std::uint64_t occupied = 0;
  for (int v = v0; v < v1; ++v) {
    const float* row = f.depth->data.data() + std::size_t(v) * std::size_t(f.camera->width);
    for (int u = u0; u < u1; ++u) {
      const float d = row[u];
      if (!(d >= f.min_depth && d <= f.max_depth)) continue;
      const int k = std::min(int((d - z_min) / gap), bins - 1);
      const std::uint64_t bit = std::uint64_t(1) << k;
      lo[k] = occupied & bit ? std::min(lo[k], d) : d;
      hi[k] = occupied & bit ? std::max(hi[k], d) : d;
      occupied |= bit;
    }
  }
  float first = 0, last = 0;
  bool open = false;
  for (; occupied; occupied &= occupied - 1) {
    const int k = __builtin_ctzll(occupied);
    if (open && lo[k] - last > gap) {
      push_segment(f, xc, yc, first - f.truncation, last + f.truncation, radius, boxes, result);
      open = false;
    }
    if (!open) first = lo[k];
    last = hi[k];
    open = true;
  }
  push_segment(f, xc, yc, first - f.truncation, last + f.truncation, radius, boxes, result);
}

/// The boxes of tile (u0, v0), from the column ranges of its tile row.
void search_tile(const SearchFrame& f, int u0, int v0, const float* col_min, const float* col_max,
                 const float* col_count, std::vector<LeafBox>& boxes, TileRowResult& result) {
  const int w = f.camera->width;
  const int u1 = std::min(u0 + f.stride, w), v1 = std::min(v0 + f.stride, f.camera->height);
  float z_min = std::numeric_limits<float>::max(), z_max = 0, counted = 0;
  for (int u = u0; u < u1; ++u) {
    z_min = std::min(z_min, col_min[u]);
    z_max = std::max(z_max, col_max[u]);
    counted += col_count[u];
  }
  const std::size_t valid = std::size_t(counted);
  if (!valid) return;
  result.valid += valid;
  // Voxel centres whose nearest pixel is in the tile lie within (u1 - u0) / 2 pixels of its
  // centre ray (u0 - 1/2 to u1 - 1/2), so within that lateral radius of the ray at the far end;
  // those a pixel at depth d updates lie between d - truncation and d + truncation (the band is
  // along the ray, and a ray is at least as long as its depth).
  const PinholeCamera& c = *f.camera;
  const double uc = 0.5 * (u0 + u1 - 1), vc = 0.5 * (v0 + v1 - 1);
  const float xc = float((uc - c.cx) / c.fx), yc = float((vc - c.cy) / c.fy);
  const double hx = 0.5 * (u1 - u0) / c.fx, hy = 0.5 * (v1 - v0) / c.fy;
  const float radius = float(std::sqrt(hx * hx + hy * hy));
  const float t = f.truncation;
  if (z_max - z_min <= 2 * t) {
    push_segment(f, xc, yc, z_min - t, z_max + t, radius, boxes, result);
    return;
  }
  push_clusters(f, u0, v0, u1, v1, z_min, z_max, xc, yc, radius, boxes, result);
}

}  // namespace

void find_touched_leaves(const DepthImage& depth, const PinholeCamera& camera,
                         const Pose& T_world_camera, const TsdfOptions& options,
                         BlockSearchScratch& scratch, TouchedLeaves& out) {
  out.leaves.clear();
  out.valid_pixels = 0;
  const int s = options.block_search_stride;
  const int tile_cols = (camera.width + s - 1) / s, tile_rows = (camera.height + s - 1) / s;
  std::vector<float> x_of_col(std::size_t(camera.width)), y_of_row(std::size_t(camera.height));
  for (int u = 0; u < camera.width; ++u) {
    x_of_col[std::size_t(u)] = float((u - camera.cx) / camera.fx);
  }
  for (int v = 0; v < camera.height; ++v) {
    y_of_row[std::size_t(v)] = float((v - camera.cy) / camera.fy);
  }
  const UsableDepths depths = usable_depths(options);
  SearchFrame f{&depth,
                &camera,
                {},
                x_of_col.data(),
                y_of_row.data(),
                depths.lo,
                depths.hi,
                float(options.truncation),
                float(options.voxel_size),
                s};
  const Eigen::Matrix3d R = T_world_camera.linear() / options.voxel_size;
  const Eigen::Vector3d t = T_world_camera.translation() / options.voxel_size;
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) f.to_voxels.r[a][b] = float(R(a, b));
    f.to_voxels.t[a] = float(t[a]);
  }
  scratch.boxes_of_tile_row.resize(std::size_t(tile_rows));
  std::vector<TileRowResult> rows(static_cast<std::size_t>(tile_rows));
  tbb::parallel_for(tbb::blocked_range<int>(0, tile_rows, 4), [&](const auto& r) {
    std::vector<float> ranges(3 * std::size_t(camera.width));
    float* col_min = ranges.data();
    float *col_max = col_min + camera.width, *col_count = col_max + camera.width;
    for (int tr = r.begin(); tr < r.end(); ++tr) {
      std::vector<LeafBox>& boxes = scratch.boxes_of_tile_row[std::size_t(tr)];
      boxes.clear();
      column_ranges(f, tr * s, std::min(tr * s + s, camera.height), col_min, col_max, col_count);
      for (int tc = 0; tc < tile_cols; ++tc) {
        search_tile(f, tc * s, tr * s, col_min, col_max, col_count, boxes, rows[std::size_t(tr)]);
      }
    }
  });
  TileRowResult all;
  for (const TileRowResult& r : rows) {
    expand(all.bounds, r.bounds);
    all.valid += r.valid;
  }
  out.valid_pixels = all.valid;
  if (all.valid == 0) return;

  const LeafBox& bounds = all.bounds;
  const std::size_t ex = std::size_t(bounds.hi[0] - bounds.lo[0] + 1),
                    ey = std::size_t(bounds.hi[1] - bounds.lo[1] + 1),
                    ez = std::size_t(bounds.hi[2] - bounds.lo[2] + 1);
  const std::size_t cells = ex * ey * ez;
  std::vector<std::uint8_t>& marks = scratch.marks;
  if (marks.size() < cells) marks.resize(cells);
  std::fill(marks.begin(), marks.begin() + std::ptrdiff_t(cells), std::uint8_t(0));
  tbb::parallel_for(tbb::blocked_range<int>(0, tile_rows, 8), [&](const auto& r) {
    for (int tr = r.begin(); tr < r.end(); ++tr) {
      for (const LeafBox& b : scratch.boxes_of_tile_row[std::size_t(tr)]) {
        for (int x = b.lo[0]; x <= b.hi[0]; ++x) {
          for (int y = b.lo[1]; y <= b.hi[1]; ++y) {
            const std::size_t at =
                (std::size_t(x - bounds.lo[0]) * ey + std::size_t(y - bounds.lo[1])) * ez;
            for (int z = b.lo[2]; z <= b.hi[2]; ++z) {
              // Several tasks may mark the same cell, all with 1: a relaxed atomic store.
              __atomic_store_n(&marks[at + std::size_t(z - bounds.lo[2])], std::uint8_t(1),
                               __ATOMIC_RELAXED);
            }
          }
        }
      }
    }
  });
  for (std::size_t x = 0; x < ex; ++x) {
    for (std::size_t y = 0; y < ey; ++y) {
      const std::uint8_t* m = marks.data() + (x * ey + y) * ez;
      for (std::size_t z = 0; z < ez; ++z) {
        if (m[z]) {
          out.leaves.push_back(
              {bounds.lo[0] + int(x), bounds.lo[1] + int(y), bounds.lo[2] + int(z)});
        }
      }
    }
  }
}

}  // namespace mm::tsdf::detail
