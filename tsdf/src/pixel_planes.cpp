// Per-pixel measurement planes (pixel_planes.h).

#include "pixel_planes.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstring>
#include <limits>

#include "avx2_clones.h"
#include "depth_range.h"

namespace mm::tsdf::detail {
namespace {

struct RowSettings {
  float min_depth, max_depth;
  float jump;  ///< neighbours whose depth differs by more lie on another surface
  bool point_to_plane;
  float inverse_footprint;  ///< 12 fx fy: depth^2 over the variance of a pixel's footprint
};

/// Eight pixels at once (GCC vector extension: the same IEEE operations lane by lane as on a
/// float, compiled to AVX2 or SSE by the target clones below).
using V8 = float __attribute__((vector_size(32)));
// Everything below is inlined into the target clones of the row functions, whose instruction set it
// then uses (an out-of-line call would also pass V8 by a different ABI in each clone).
#define MM_INLINE inline __attribute__((always_inline))

MM_INLINE float pick(bool m, float a, float b) { return m ? a : b; }
template <typename M>
MM_INLINE V8 pick(M m, V8 a, V8 b) {
  return m ? a : b;
}
MM_INLINE float root(float x) { return std::sqrt(x); }
MM_INLINE V8 root(V8 x) {
  V8 r;
  for (int k = 0; k < 8; ++k) r[k] = std::sqrt(x[k]);
  return r;
}
/// |x| for comparisons (the sign of a zero may differ between the two versions).
MM_INLINE float magnitude(float x) { return std::abs(x); }
MM_INLINE V8 magnitude(V8 x) { return pick(x < 0, -x, x); }
template <typename T>
MM_INLINE T constant(float c) {
  return T{} + c;
}
template <typename T>
MM_INLINE T load(const float* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}
template <typename T>
MM_INLINE void store(float* p, T v) {
  std::memcpy(p, &v, sizeof(T));
}

template <typename T>
struct Neighbours {
  T left, right, up, down;  ///< depths, 0 where outside the image
  T x_left, x_right;
  float y_up, y_down;
};

/// Whether neighbour depth e lies on the same surface as centre depth d.
template <typename T>
MM_INLINE auto same_surface(T e, T d, const RowSettings& s) {
  return (e >= s.min_depth) & (e <= s.max_depth) & (magnitude(e - d) <= s.jump);
}

/// Whether the surface at depth d ends towards neighbour depth e by a depth jump: e has depth and
/// is farther by more than the jump (the near side of the jump). A missing neighbour (a dropout,
/// or off the image) ends nothing here: holes are told from dropouts per tile, by how many pixels
/// they miss (tile_ends_surface).
template <typename T>
MM_INLINE auto ends_towards(T e, T d, const RowSettings& s) {
  return (e >= s.min_depth) & (e <= s.max_depth) & (e - d > s.jump);
}

/// Per tile, what its first pass measures for the second one: the depth noise's variance sigma^2,
/// and along rows and along columns the mean square of the surface's slope (depth change per
/// pixel) with that noise taken out.
struct TilePriors {
  const float* noise_variance;  ///< per column: the variance of the column's tile
  const float* row_slope_power;
  const float* column_slope_power;
};

/// How much of a measured slope to keep: the Wiener gain P / (P + sigma^2 k) of a measurement
/// whose noise variance is sigma^2 k (k = 1/2 for a central difference over two pixels halved,
/// 2 for a one-sided one) on a slope of prior mean square P, the tile's. Where the noise hides
/// the slope (P small against it), the slope goes to 0, the plane facing the optical axis that
/// the projective distance uses; where the slope stands out of the noise, it is kept. Where the
/// tile measured no noise (sigma = 0), every slope is kept as it is.
template <typename T>
MM_INLINE T slope_gain(T power, T noise_variance, T units) {
  const T zero = constant<T>(0.0f);
  const T denominator = power + noise_variance * units;
  return pick(noise_variance > zero,
              pick(denominator > zero,
                   power / pick(denominator > zero, denominator, constant<T>(1.0f)), zero),
              constant<T>(1.0f));
}

/// Neighbour depth e moved towards the centre depth d so that their difference is `gain` of what
/// it was (e itself at gain 1, so that noise-free frames give the planes of the differences as
/// measured).
template <typename T>
MM_INLINE T towards(T e, T d, T gain) {
  return pick(gain < constant<T>(1.0f), d + gain * (e - d), e);
}

/// The share of a pixel's variance along its ray that its depth noise has against its footprint:
/// q = sigma^2 ray^2 / m^2, sigma the tile's noise deviation, m^2 = d^2 / (12 fx fy) the variance
/// of a position uniform across the pixel's footprint. The kernel weighs a measurement
/// c (q + 1) / (c^2 q + 1) (voxel_update.cpp, grazing_factor). 0 without depth.
template <typename T>
MM_INLINE T noise_share(T d, T ray, T noise_variance, const RowSettings& s) {
  return noise_variance * (ray * ray) * constant<T>(s.inverse_footprint) / (d * d);
}

/// The plane of pixels at depth d, ray (x, y, 1) in the camera frame; writes slot `i` (T = float:
/// one pixel; T = V8: eight). `noise_variance`, `row_power`, `column_power`: its tile's
/// TilePriors. Selects only, no branches.
template <typename T>
MM_INLINE void plane_of_pixel(T d, T x, float y, const Neighbours<T>& nb, T noise_variance,
                              T row_power, T column_power, const RowSettings& s, float* nx,
                              float* ny, float* nz, float* offset, float* edge, float* share,
                              int i) {
  const auto valid = (d >= s.min_depth) & (d <= s.max_depth);
  const T px = x * d, py = y * d, pz = d;
  // Tangents from the neighbours on the same surface: central differences, one-sided at edges.
  const auto l = same_surface(nb.left, d, s), r = same_surface(nb.right, d, s);
  const auto u = same_surface(nb.up, d, s), w = same_surface(nb.down, d, s);
  // Where the visible surface ends at a depth jump: a 4-neighbour farther by more than the jump
  // (the near side; the far side's surface goes on behind the occluder). Pixels without depth are
  // counted per tile instead (tile_ends_surface).
  const auto ends = valid & (ends_towards(nb.left, d, s) | ends_towards(nb.right, d, s) |
                             ends_towards(nb.up, d, s) | ends_towards(nb.down, d, s));
  store(edge + i, pick(ends, constant<T>(1.0f), constant<T>(0.0f)));
  const T zero = constant<T>(0.0f);
  // The depth differences the tangents are taken across, each shrunk by its slope's gain.
  const T half = constant<T>(0.5f), two = constant<T>(2.0f);
  const T row_gain = slope_gain(row_power, noise_variance, pick(l & r, half, two));
  const T column_gain = slope_gain(column_power, noise_variance, pick(u & w, half, two));
  const T right = towards(nb.right, d, row_gain), left = towards(nb.left, d, row_gain);
  const T down = towards(nb.down, d, column_gain), up = towards(nb.up, d, column_gain);
  const T rx = pick(r, nb.x_right * right, px), rz = pick(r, right, pz);
  const T lx = pick(l, nb.x_left * left, px), lz = pick(l, left, pz);
  const T ry = pick(r, y * right, py), ly = pick(l, y * left, py);
  const T tux = rx - lx, tuy = ry - ly, tuz = rz - lz;
  const T dx = pick(w, x * down, px), dy = pick(w, nb.y_down * down, py);
  const T dz = pick(w, down, pz);
  const T ux = pick(u, x * up, px), uy = pick(u, nb.y_up * up, py), uz = pick(u, up, pz);
  const T tvx = dx - ux, tvy = dy - uy, tvz = dz - uz;
  const T cx = tuy * tvz - tuz * tvy, cy = tuz * tvx - tux * tvz, cz = tux * tvy - tuy * tvx;
  const T norm2 = cx * cx + cy * cy + cz * cz;
  const T along = cx * px + cy * py + cz * pz;
  const auto has_plane = (norm2 > 0) & (along != 0);
  const T one = constant<T>(1.0f);
  const T ray = root(one + x * x + y * y);
  // The projective distance, (d - z) * ray, is the plane z = d scaled by the ray length.
  const T nan = constant<T>(std::numeric_limits<float>::quiet_NaN());
  const T d_ray = d * ray;
  store(offset + i, pick(valid, d_ray, nan));
  if (!s.point_to_plane) {
    store(nx + i, zero);
    store(ny + i, zero);
    store(nz + i, -ray);
    store(share + i, pick(valid, noise_share(d, ray, noise_variance, s), zero));
    return;
  }
  // The tangent plane through P, normal c, scaled so that n . X + d ray is the distance along
  // the ray (n . P = -d ray): n = c d ray / -(c . P), facing the camera, |n| = 1 / cosine between
  // ray and normal. One division: normalising c first would cancel out.
  const T factor = -d_ray / pick(has_plane, along, one);
  store(nx + i, pick(has_plane, cx * factor, zero));
  store(ny + i, pick(has_plane, cy * factor, zero));
  store(nz + i, pick(has_plane, cz * factor, -ray));
  store(share + i, pick(valid, noise_share(d, ray, noise_variance, s), zero));
}

/// Per column of a tile row, the sums its first pass adds up.
struct ColumnSums {
  float* second_difference;  ///< |second differences| (tile_noise)
  float* second_difference_count;
  float* row_slope2;  ///< squared slopes along the row, depth change per pixel
  float* row_units;   ///< their noise variances in units of sigma^2: 1/2 central, 2 one-sided
  float* row_count;
  float* column_slope2;
  float* column_units;
  float* column_count;
};

/// One direction's slope at depth d between neighbours a (before) and b (after) where they lie on
/// d's surface: central (b - a) / 2, of noise variance sigma^2 / 2, or one-sided, of 2 sigma^2;
/// added to the sums in slot `i`.
template <typename T, typename M>
MM_INLINE void add_slope(T d, T a, T b, M a_ok, M b_ok, M valid, float* slope2, float* units,
                         float* count, int i) {
  const T zero = constant<T>(0.0f), one = constant<T>(1.0f);
  const T slope = pick(a_ok & b_ok, (b - a) * constant<T>(0.5f), pick(b_ok, b - d, d - a));
  const auto any = valid & (a_ok | b_ok);
  store(slope2 + i, load<T>(slope2 + i) + pick(any, slope * slope, zero));
  store(units + i, load<T>(units + i) +
                       pick(any, pick(a_ok & b_ok, constant<T>(0.5f), constant<T>(2.0f)), zero));
  store(count + i, load<T>(count + i) + pick(any, one, zero));
}

/// What the first pass measures at the pixel at depth d, added to the tile row's per-column sums
/// in slot `i`: the second differences of the depth along the row and the column where all three
/// pixels lie on one surface (near 0 on a smooth surface whatever its slant, and of variance
/// 6 sigma^2 for independent depth noise of deviation sigma: tile_noise), and the slopes.
template <typename T>
MM_INLINE void tile_statistics_of_pixel(T d, const Neighbours<T>& nb, const RowSettings& s,
                                        const ColumnSums& sums, int i) {
  const auto valid = (d >= s.min_depth) & (d <= s.max_depth);
  const auto l = same_surface(nb.left, d, s), r = same_surface(nb.right, d, s);
  const auto u = same_surface(nb.up, d, s), w = same_surface(nb.down, d, s);
  const auto across_row = valid & l & r, across_column = valid & u & w;
  const T zero = constant<T>(0.0f), one = constant<T>(1.0f);
  const T row_second = magnitude(nb.left + nb.right - (d + d));
  const T column_second = magnitude(nb.up + nb.down - (d + d));
  store(sums.second_difference + i,
        load<T>(sums.second_difference + i) +
            (pick(across_row, row_second, zero) + pick(across_column, column_second, zero)));
  store(sums.second_difference_count + i,
        load<T>(sums.second_difference_count + i) +
            (pick(across_row, one, zero) + pick(across_column, one, zero)));
  add_slope(d, nb.left, nb.right, l, r, valid, sums.row_slope2, sums.row_units, sums.row_count, i);
  add_slope(d, nb.up, nb.down, u, w, valid, sums.column_slope2, sums.column_units,
            sums.column_count, i);
}

/// The neighbours of pixel u of a row (one pixel), depth 0 beyond the image's sides.
MM_INLINE Neighbours<float> neighbours_of(const float* up, const float* row, const float* down,
                                          const float* xs, float y_up, float y_down, int width,
                                          int u) {
  return {u > 0 ? row[u - 1] : 0.0f, u + 1 < width ? row[u + 1] : 0.0f, up[u], down[u],
          u > 0 ? xs[u - 1] : 0.0f,  u + 1 < width ? xs[u + 1] : 0.0f,  y_up,  y_down};
}

/// The neighbours of pixels u .. u + 7 of a row, none of them in the first or last column.
MM_INLINE Neighbours<V8> neighbours_of_eight(const float* up, const float* row, const float* down,
                                             const float* xs, float y_up, float y_down, int u) {
  return {load<V8>(row + u - 1),
          load<V8>(row + u + 1),
          load<V8>(up + u),
          load<V8>(down + u),
          load<V8>(xs + u - 1),
          load<V8>(xs + u + 1),
          y_up,
          y_down};
}

/// One row's statistics added to the tile row's column sums. `up` and `down` are rows of zeros at
/// the image border. Columns 0 and width - 1 have one horizontal neighbour.
MM_AVX2_CLONES void tile_statistics_of_row(const float* up, const float* row, const float* down,
                                           const float* xs, int width, const RowSettings& s,
                                           const ColumnSums& sums) {
  for (const int u : {0, width - 1}) {
    tile_statistics_of_pixel(row[u], neighbours_of(up, row, down, xs, 0, 0, width, u), s, sums, u);
    if (width == 1) break;  // one column: do it once
  }
  int u = 1;
  for (; u + 8 < width; u += 8) {
    tile_statistics_of_pixel(load<V8>(row + u), neighbours_of_eight(up, row, down, xs, 0, 0, u), s,
                             sums, u);
  }
  for (; u + 1 < width; ++u) {
    tile_statistics_of_pixel(row[u], neighbours_of(up, row, down, xs, 0, 0, width, u), s, sums, u);
  }
}

/// One row of planes, structure of arrays, and the row's edge flags (1: the visible surface ends
/// at this pixel), with each column's tile priors. `up` and `down` are rows of zeros at the image
/// border.
MM_AVX2_CLONES void planes_of_row(const float* up, const float* row, const float* down,
                                  const float* xs, float y, float y_up, float y_down, int width,
                                  const TilePriors& priors, const RowSettings& s, float* nx,
                                  float* ny, float* nz, float* offset, float* edge, float* share) {
  // Columns 0 and width - 1 have one horizontal neighbour (the other reads as depth 0).
  for (const int u : {0, width - 1}) {
    plane_of_pixel(row[u], xs[u], y, neighbours_of(up, row, down, xs, y_up, y_down, width, u),
                   priors.noise_variance[u], priors.row_slope_power[u],
                   priors.column_slope_power[u], s, nx, ny, nz, offset, edge, share, u);
    if (width == 1) break;  // one column: do it once
  }
  int u = 1;
  for (; u + 8 < width; u += 8) {
    plane_of_pixel(load<V8>(row + u), load<V8>(xs + u), y,
                   neighbours_of_eight(up, row, down, xs, y_up, y_down, u),
                   load<V8>(priors.noise_variance + u), load<V8>(priors.row_slope_power + u),
                   load<V8>(priors.column_slope_power + u), s, nx, ny, nz, offset, edge, share, u);
  }
  for (; u + 1 < width; ++u) {
    plane_of_pixel(row[u], xs[u], y, neighbours_of(up, row, down, xs, y_up, y_down, width, u),
                   priors.noise_variance[u], priors.row_slope_power[u],
                   priors.column_slope_power[u], s, nx, ny, nz, offset, edge, share, u);
  }
}

/// Packs a row into the per-pixel records the voxel kernel loads in one go.
MM_AVX2_CLONES void pack_row(int width, const float* nx, const float* ny, const float* nz,
                             const float* offset, float* plane) {
  for (int u = 0; u < width; ++u) {
    plane[4 * u] = nx[u];
    plane[4 * u + 1] = ny[u];
    plane[4 * u + 2] = nz[u];
    plane[4 * u + 3] = offset[u];
  }
}

/// Folds one row into its tile row's per-column counts of edge pixels and of pixels without
/// depth, and nearest valid depths. `border_row`: the row is the image's first or last. The edge
/// flags of the image's outermost pixels (that row, and the first and last columns) are not
/// counted: they see one side of their neighbourhood only, and the field of view, not the
/// surface, stops there.
MM_AVX2_CLONES void fold_row_into_columns(int width, const float* __restrict row,
                                          const float* __restrict edge, bool border_row,
                                          const RowSettings& s, float* __restrict col_edges,
                                          float* __restrict col_missing,
                                          float* __restrict col_z_min) {
  const float none = std::numeric_limits<float>::max();
  auto fold = [&](int u, bool border) {
    const float d = row[u];
    const bool ok = (d >= s.min_depth) & (d <= s.max_depth);
    col_edges[u] += (border && ok) ? 0.0f : edge[u];
    col_missing[u] += ok ? 0.0f : 1.0f;
    col_z_min[u] = std::min(col_z_min[u], ok ? d : none);
  };
  // Columns 0 and width - 1 outside the loop; eight columns at a time in between, the same
  // operations as fold's (std::min(a, b) is b < a ? b : a).
  fold(0, true);
  const float counted_if_ok = border_row ? 0.0f : 1.0f;
  int u = 1;
  for (; u + 8 < width; u += 8) {
    const V8 d = load<V8>(row + u);
    const auto ok = (d >= s.min_depth) & (d <= s.max_depth);
    store(col_edges + u,
          load<V8>(col_edges + u) +
              pick(ok, constant<V8>(counted_if_ok), constant<V8>(1.0f)) * load<V8>(edge + u));
    store(col_missing + u,
          load<V8>(col_missing + u) + pick(ok, constant<V8>(0.0f), constant<V8>(1.0f)));
    const V8 z_old = load<V8>(col_z_min + u), z = pick(ok, d, constant<V8>(none));
    store(col_z_min + u, pick(z < z_old, z, z_old));
  }
  for (; u + 1 < width; ++u) fold(u, border_row);
  if (width > 1) fold(width - 1, true);
}

/// The deviation of independent depth noise, sigma, from the mean absolute second difference
/// over a tile: a second difference of such noise is normal with variance 6 sigma^2, so its mean
/// absolute value is sqrt(6) sigma sqrt(2 / pi). 0 where nothing was measured.
float noise_of_second_differences(float sum, float count) {
  return count > 0 ? sum / count * float(std::sqrt(M_PI / 12.0)) : 0.0f;
}

/// A tile's sums of its first pass, over its columns, and its noise.
struct TileStatistics {
  float noise = 0;  ///< deviation, metres (noise_of_second_differences)
  float row_slope2 = 0, row_units = 0, row_count = 0;
  float column_slope2 = 0, column_units = 0, column_count = 0;
};

TileStatistics tile_statistics(const ColumnSums& sums, int u_begin, int u_end) {
  TileStatistics t;
  float second_sum = 0, second_count = 0;
  for (int u = u_begin; u < u_end; ++u) {
    second_sum += sums.second_difference[u];
    second_count += sums.second_difference_count[u];
    t.row_slope2 += sums.row_slope2[u];
    t.row_units += sums.row_units[u];
    t.row_count += sums.row_count[u];
    t.column_slope2 += sums.column_slope2[u];
    t.column_units += sums.column_units[u];
    t.column_count += sums.column_count[u];
  }
  t.noise = noise_of_second_differences(second_sum, second_count);
  return t;
}

/// The mean square of a tile's true slopes in one direction: the measured slopes' mean square
/// less the noise's share of it (each slope's noise variance is sigma^2 times its units), at
/// least 0. 0 where no slope was measured.
float slope_power(float slope2, float units, float count, float noise_variance) {
  return count > 0 ? std::max(0.0f, (slope2 - noise_variance * units) / count) : 0.0f;
}

/// Whether the visible surface ends inside a tile, from its counts of depth-jump edge pixels and
/// of pixels without depth: a jump crosses it, or it has a real hole (a quarter of its pixels
/// missing: background, a shadow, beyond the depth range). Scattered dropouts (a sensor's missing
/// pixels inside a surface, 0.5-2 % of the synthetic frames) do not end a surface.
bool tile_ends_surface(float edges, float missing) {
  constexpr float kHolePixels = kExtentTile * kExtentTile / 4;
  return missing >= kHolePixels || edges > 0;
}

#undef MM_INLINE

}  // namespace

void PixelPlanes::resize(int w, int h) {
  width = w;
  height = h;
  const std::size_t n = std::size_t(w) * std::size_t(h);
  plane.resize(4 * n);
  noise_share.resize(n);
  tile_cols = (w + kExtentTile - 1) / kExtentTile;
  tile_rows = (h + kExtentTile - 1) / kExtentTile;
  const std::size_t tiles = std::size_t(tile_cols) * std::size_t(tile_rows);
  tile_edge.resize(tiles);
  tile_z_min.resize(tiles);
  tile_noise.resize(tiles);
}

void compute_pixel_planes(const DepthImage& depth, const PinholeCamera& camera,
                          const TsdfOptions& options, PixelPlanes& planes) {
  planes.resize(camera.width, camera.height);
  std::vector<float> xs(std::size_t(camera.width)), ys(std::size_t(camera.height));
  for (int u = 0; u < camera.width; ++u) xs[std::size_t(u)] = float((u - camera.cx) / camera.fx);
  for (int v = 0; v < camera.height; ++v) ys[std::size_t(v)] = float((v - camera.cy) / camera.fy);
  const UsableDepths depths = usable_depths(options);
  const bool point_to_plane = options.distance == Distance::kPointToPlane;
  const RowSettings s{depths.lo, depths.hi, float(options.truncation), point_to_plane,
                      float(12.0 * camera.fx * camera.fy)};
  const int w = camera.width, h = camera.height;
  const std::vector<float> zeros(std::size_t(w), 0.0f);
  const float none = std::numeric_limits<float>::max();
  // Parallel over rows of tiles, so that each task also reduces its tiles' edge flags. Per tile
  // row, two passes: the first measures each tile's noise and slopes, which the planes need.
  tbb::parallel_for(tbb::blocked_range<int>(0, planes.tile_rows, 2), [&](const auto& r) {
    std::vector<float> soa(20 * std::size_t(w));
    float* nx = soa.data();
    float *ny = nx + w, *nz = ny + w, *offset = nz + w, *edge = offset + w;
    float *col_edges = edge + w, *col_missing = col_edges + w, *col_z_min = col_missing + w;
    float* sums_start = col_z_min + w;
    const ColumnSums sums{sums_start,         sums_start + w,     sums_start + 2 * w,
                          sums_start + 3 * w, sums_start + 4 * w, sums_start + 5 * w,
                          sums_start + 6 * w, sums_start + 7 * w};
    float* priors_start = sums_start + 8 * w;
    float* share = priors_start + 3 * w;
    const TilePriors priors{priors_start, priors_start + w, priors_start + 2 * w};
    for (int tr = r.begin(); tr < r.end(); ++tr) {
      std::fill(col_edges, col_edges + w, 0.0f);
      std::fill(col_missing, col_missing + w, 0.0f);
      std::fill(col_z_min, col_z_min + w, none);
      std::fill(sums_start, sums_start + 8 * w, 0.0f);
      const int v_begin = tr * kExtentTile, v_end = std::min(h, (tr + 1) * kExtentTile);
      auto rows_around = [&](int v) {
        const float* row = depth.data.data() + std::size_t(v) * std::size_t(w);
        return std::array<const float*, 3>{v > 0 ? row - w : zeros.data(), row,
                                           v + 1 < h ? row + w : zeros.data()};
      };
      for (int v = v_begin; v < v_end; ++v) {
        const auto [up, row, down] = rows_around(v);
        tile_statistics_of_row(up, row, down, xs.data(), w, s, sums);
      }
      for (int tc = 0; tc < planes.tile_cols; ++tc) {
        const int u_begin = tc * kExtentTile, u_end = std::min(w, (tc + 1) * kExtentTile);
        const TileStatistics tile = tile_statistics(sums, u_begin, u_end);
        planes.tile_noise[std::size_t(tr) * std::size_t(planes.tile_cols) + std::size_t(tc)] =
            tile.noise;
        const float variance = tile.noise * tile.noise;
        std::fill(priors_start + u_begin, priors_start + u_end, variance);
        std::fill(priors_start + w + u_begin, priors_start + w + u_end,
                  slope_power(tile.row_slope2, tile.row_units, tile.row_count, variance));
        std::fill(priors_start + 2 * w + u_begin, priors_start + 2 * w + u_end,
                  slope_power(tile.column_slope2, tile.column_units, tile.column_count, variance));
      }
      for (int v = v_begin; v < v_end; ++v) {
        const auto [up, row, down] = rows_around(v);
        planes_of_row(up, row, down, xs.data(), ys[std::size_t(v)],
                      v > 0 ? ys[std::size_t(v) - 1] : 0.0f,
                      v + 1 < h ? ys[std::size_t(v) + 1] : 0.0f, w, priors, s, nx, ny, nz, offset,
                      edge, share);
        const std::size_t at = std::size_t(v) * std::size_t(w);
        pack_row(w, nx, ny, nz, offset, planes.plane.data() + 4 * at);
        std::copy(share, share + w, planes.noise_share.data() + at);
        fold_row_into_columns(w, row, edge, v == 0 || v + 1 == h, s, col_edges, col_missing,
                              col_z_min);
      }
      for (int tc = 0; tc < planes.tile_cols; ++tc) {
        float edges = 0, missing = 0, z = none;
        for (int u = tc * kExtentTile; u < std::min(w, (tc + 1) * kExtentTile); ++u) {
          edges += col_edges[u];
          missing += col_missing[u];
          z = std::min(z, col_z_min[u]);
        }
        const std::size_t t = std::size_t(tr) * std::size_t(planes.tile_cols) + std::size_t(tc);
        planes.tile_edge[t] = tile_ends_surface(edges, missing);
        planes.tile_z_min[t] = z;
      }
    }
  });
}

}  // namespace mm::tsdf::detail
