// Per-tile bound of the band behind the surface (surface_extent.h).

#include "surface_extent.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

namespace mm::tsdf::detail {
namespace {

/// The band behind a surface reaches at least this many deviations of its tile's depth noise.
constexpr float kNoiseDeviations = 3.0f;

constexpr int kFar = std::numeric_limits<int>::max() / 4;

/// Per tile row, the distance (in tiles) from each tile to the nearest edge tile of the same row,
/// and that edge tile's nearest depth: a scan each way.
void row_distances(const PixelPlanes& planes, int r, int* h, float* h_z) {
  const int cols = planes.tile_cols;
  const std::uint8_t* edge = planes.tile_edge.data() + std::size_t(r) * std::size_t(cols);
  const float* z = planes.tile_z_min.data() + std::size_t(r) * std::size_t(cols);
  int last = -1;
  for (int c = 0; c < cols; ++c) {
    if (edge[c]) last = c;
    h[c] = last < 0 ? kFar : c - last;
    h_z[c] = last < 0 ? 0.0f : z[last];
  }
  last = -1;
  for (int c = cols - 1; c >= 0; --c) {
    if (edge[c]) last = c;
    if (last >= 0 && last - c < h[c]) {
      h[c] = last - c;
      h_z[c] = z[last];
    }
  }
}

/// Where the parabola of row q starts to lie below that of an earlier row p: the row num / den
/// (den > 0), kept as a fraction so that comparisons are exact integer products (the divisions
/// of the double version sat on the loop's critical path).
struct Crossing {
  long num, den;
  bool after(const Crossing& o) const { return num * o.den > o.num * den; }
  bool at_or_before(long r) const { return num <= r * den; }
};

/// Along one column of tiles (stride `cols`), the squared distance from each tile to the nearest
/// edge tile, D(r) = min over rows q of h(q)^2 + (r - q)^2, and that edge's depth: the lower
/// envelope of parabolas (Felzenszwalb and Huttenlocher), linear in the rows. Rows without an
/// edge in reach (h = kFar) take no part. v[0..k] are the envelope's rows, boundary[j] where
/// row v[j]'s parabola starts to be the lowest (boundary[0]: from the first row on).
void column_distances(const int* h, const float* h_z, int rows, int cols, long* d2, float* source_z,
                      int* v, Crossing* boundary) {
  auto height = [&](int q) {
    const long hq = h[std::size_t(q) * std::size_t(cols)];
    return hq * hq + long(q) * q;
  };
  int k = -1;
  for (int q = 0; q < rows; ++q) {
    if (h[std::size_t(q) * std::size_t(cols)] >= kFar) continue;
    const long fq = height(q);
    while (k >= 0) {
      const int p = v[k];
      const Crossing s{fq - height(p), 2L * (q - p)};
      if (k == 0 || s.after(boundary[k])) {
        ++k;
        v[k] = q;
        boundary[k] = s;
        break;
      }
      --k;
    }
    if (k < 0) {
      k = 0;
      v[0] = q;
    }
  }
  int j = 0;
  for (int r = 0; r < rows; ++r) {
    const std::size_t at = std::size_t(r) * std::size_t(cols);
    if (k < 0) {
      d2[at] = std::numeric_limits<long>::max();
      continue;
    }
    while (j < k && boundary[j + 1].at_or_before(r)) ++j;
    const int q = v[j];
    const long dh = h[std::size_t(q) * std::size_t(cols)];
    d2[at] = dh * dh + long(r - q) * (r - q);
    source_z[at] = h_z[std::size_t(q) * std::size_t(cols)];
  }
}

}  // namespace

void compute_behind_limits(const PixelPlanes& planes, const PinholeCamera& camera,
                           const TsdfOptions& options, ExtentScratch& scratch,
                           std::vector<float>& neg_limit) {
  const int cols = planes.tile_cols, rows = planes.tile_rows;
  const std::size_t n = planes.tile_edge.size();
  std::vector<int>& h = scratch.row_distance;
  std::vector<float>& h_z = scratch.row_source_z;
  h.resize(n);
  h_z.resize(n);
  tbb::parallel_for(tbb::blocked_range<int>(0, rows, 8), [&](const auto& r) {
    for (int row = r.begin(); row < r.end(); ++row) {
      const std::size_t at = std::size_t(row) * std::size_t(cols);
      row_distances(planes, row, h.data() + at, h_z.data() + at);
    }
  });
  std::vector<long>& d2 = scratch.distance2;
  std::vector<float>& source_z = scratch.source_z;
  d2.resize(n);
  source_z.resize(n);
  tbb::parallel_for(tbb::blocked_range<int>(0, cols, 8), [&](const auto& r) {
    std::vector<int> v(std::size_t(rows) + 1);
    std::vector<Crossing> boundary(std::size_t(rows) + 1);
    for (int c = r.begin(); c < r.end(); ++c) {
      column_distances(h.data() + c, h_z.data() + c, rows, cols, d2.data() + c, source_z.data() + c,
                       v.data(), boundary.data());
    }
  });
  neg_limit.resize(n);
  // Any two pixels of two tiles whose centres are D tiles apart are at least
  // D * tile - (tile - 1) * sqrt(2) pixels apart. Metres per pixel at depth z: z / f.
  const float tile = float(kExtentTile);
  const float corner = float((kExtentTile - 1) * std::sqrt(2.0));
  const float per_pixel = float(1.0 / std::max(camera.fx, camera.fy));
  const float hi = float(options.truncation);
  const float lo = std::min(float(options.min_behind_band_voxels * options.voxel_size), hi);
  const float jump = float(options.truncation), max_depth = float(options.max_depth);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 1024), [&](const auto& r) {
    for (std::size_t t = r.begin(); t < r.end(); ++t) {
      // No edge at all, or one whose surface is nearer than this tile's by more than the jump
      // (an occluder's: this tile's surface goes on behind it): the whole truncation.
      if (d2[t] == std::numeric_limits<long>::max() || planes.tile_z_min[t] - source_z[t] > jump) {
        neg_limit[t] = -hi;
        continue;
      }
      const float z = std::min(planes.tile_z_min[t], max_depth);
      const float pixels = std::max(0.0f, std::sqrt(float(d2[t])) * tile - corner);
      // Never inside the measurement's own noise: cutting the band at less than three
      // deviations behind a noisy surface drops the deeper part of its scatter, biases the
      // averaged distances positive and moves the surface away from the camera.
      const float least = std::min(std::max(lo, kNoiseDeviations * planes.tile_noise[t]), hi);
      neg_limit[t] = -std::clamp(pixels * z * per_pixel, least, hi);
    }
  });
}

}  // namespace mm::tsdf::detail
