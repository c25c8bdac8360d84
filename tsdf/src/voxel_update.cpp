// The per-voxel update of one block (voxel_update.h). The scalar and the AVX2 kernel must stay
// operation-for-operation the same: each float expression is written in one order in both, with
// no fused multiply-add (-ffp-contract=off for this library), and IEEE division, so each lane of
// the vector kernel computes the bits the scalar kernel computes for that voxel.
//
// The AVX2 kernel takes two passes over a block: it projects every column first (arithmetic
// only), then updates the columns that reach the image, asking for the cache lines of the planes
// of the column kPrefetchAhead further on before loading this one's. The plane loads (random
// reads of a 4.9 MB table on 640 x 480) are what the one-pass kernel waited on; prefetching took
// about a third off the kernel's time on sevenscenes.

#include "voxel_update.h"

#include <immintrin.h>

#include <algorithm>
#include <cmath>

namespace mm::tsdf::detail {
namespace {

constexpr int kDim = 8;

/// Camera-frame position of the block's voxel 0, in double (voxel indices can be large), then
/// float for the per-voxel steps.
void block_base(const BlockBuffers& b, const FrameKernel& f, float base[3]) {
  for (int c = 0; c < 3; ++c) {
    base[c] = float(f.origin_c[c] + double(f.step_x[c]) * b.origin[0] +
                    double(f.step_y[c]) * b.origin[1] + double(f.step_z[c]) * b.origin[2]);
  }
}

/// Camera-frame position of voxel (i, j, 0) of the block.
void column_start(const float base[3], const FrameKernel& f, int i, int j, float col[3]) {
  for (int c = 0; c < 3; ++c) col[c] = (base[c] + f.step_x[c] * float(i)) + f.step_y[c] * float(j);
}

/// Seed eq. (4)-(6): weighted running averages of the truncated distance and the colour, and the
/// capped weight sum (eq. 5). Voxel n of the block, measured as `sdf` with weight w at pixel p.
inline void fold_in(const BlockBuffers& b, const FrameKernel& f, int n, float sdf, float w) {
  const float w_old = b.weight[n];
  const float w_sum = w_old + w;
  const float tsdf = std::min(sdf, f.truncation);
  b.distance[n] = (b.distance[n] * w_old + tsdf * w) / w_sum;
  b.weight[n] = std::min(w_sum, f.max_weight);
}

inline void fold_in_color(const BlockBuffers& b, const FrameKernel& f, int n, float w_old, float w,
                          float w_sum, int p) {
  const std::uint8_t* rgb = f.rgb + 3 * std::size_t(p);
  float* c = b.color + 3 * std::size_t(n);
  for (int ch = 0; ch < 3; ++ch) c[ch] = (c[ch] * w_old + float(rgb[ch]) * w) / w_sum;
}

/// A measurement's weight for its grazing angle: c (q + 1) / (c^2 q + 1) for cosine c between
/// ray and normal and noise share q (PixelPlanes::noise_share). It is c times the variance a
/// head-on view of the pixel would have over this one's along the normal: depth noise of
/// deviation sigma moves the point by c sigma ray along the normal (sigma ray head-on), and the
/// footprint adds the same variance at any angle. So grazing views weigh c where the footprint
/// dominates (noise-free frames) and up to 1 / c where the depth noise does: their noise lies
/// mostly along the surface.
inline float grazing_factor(float cosine, float share) {
  return cosine * (share + 1.0f) / (cosine * cosine * share + 1.0f);
}

__attribute__((target("avx2"))) inline __m256 grazing_factor(__m256 cosine, __m256 share) {
  const __m256 one = _mm256_set1_ps(1.0f);
  return _mm256_div_ps(_mm256_mul_ps(cosine, _mm256_add_ps(share, one)),
                       _mm256_add_ps(_mm256_mul_ps(_mm256_mul_ps(cosine, cosine), share), one));
}

/// The planes of lanes lo and hi in the low and high halves of one register.
__attribute__((target("avx2"))) inline __m256 two_planes(const float* planes, int lo, int hi) {
  return _mm256_set_m128(_mm_loadu_ps(planes + 4 * std::size_t(hi)),
                         _mm_loadu_ps(planes + 4 * std::size_t(lo)));
}

/// The planes (4 floats each) of the pixels of 8 lanes, transposed into one register per
/// component.
__attribute__((target("avx2"))) inline void load_planes(const float* planes, const int px[8],
                                                        __m256& a, __m256& b, __m256& c,
                                                        __m256& d) {
  const __m256 r0 = two_planes(planes, px[0], px[4]), r1 = two_planes(planes, px[1], px[5]);
  const __m256 r2 = two_planes(planes, px[2], px[6]), r3 = two_planes(planes, px[3], px[7]);
  const __m256 t0 = _mm256_unpacklo_ps(r0, r1), t1 = _mm256_unpackhi_ps(r0, r1);
  const __m256 t2 = _mm256_unpacklo_ps(r2, r3), t3 = _mm256_unpackhi_ps(r2, r3);
  a = _mm256_shuffle_ps(t0, t2, 0x44);
  b = _mm256_shuffle_ps(t0, t2, 0xEE);
  c = _mm256_shuffle_ps(t1, t3, 0x44);
  d = _mm256_shuffle_ps(t1, t3, 0xEE);
}

/// Channel `ch` of the colours of pixels px[0..7], as floats.
__attribute__((target("avx2"))) inline __m256 channel_of(const std::uint8_t* rgb, const int px[8],
                                                         int ch) {
  const std::uint8_t* p = rgb + ch;
  return _mm256_cvtepi32_ps(_mm256_setr_epi32(
      p[3 * std::size_t(px[0])], p[3 * std::size_t(px[1])], p[3 * std::size_t(px[2])],
      p[3 * std::size_t(px[3])], p[3 * std::size_t(px[4])], p[3 * std::size_t(px[5])],
      p[3 * std::size_t(px[6])], p[3 * std::size_t(px[7])]));
}

/// fold_in_color's running average for one channel of 8 lanes; lanes not in `update` keep `old`.
__attribute__((target("avx2"))) inline __m256 fold_channel(__m256 old, __m256 measured,
                                                           __m256 w_old, __m256 w, __m256 w_sum,
                                                           __m256 update) {
  const __m256 updated =
      _mm256_div_ps(_mm256_add_ps(_mm256_mul_ps(old, w_old), _mm256_mul_ps(measured, w)), w_sum);
  return _mm256_blendv_ps(old, updated, update);
}

/// Seed eq. (4) for the colours of the 8 voxels of a column at once, the same operations per lane
/// as fold_in_color: `color` holds their 24 floats (RGB interleaved), `px` their pixels; lanes
/// not in `update` keep their values. The three registers are split into one per channel by
/// blends (each lane from the register holding that channel there) and permutes, and merged
/// back the same way.
__attribute__((target("avx2"))) inline void update_colors(float* color, const std::uint8_t* rgb,
                                                          const int px[8], __m256 w_old, __m256 w,
                                                          __m256 w_sum, __m256 update) {
  const __m256 a = _mm256_loadu_ps(color), b = _mm256_loadu_ps(color + 8),
               c = _mm256_loadu_ps(color + 16);
  // Element 3k + ch is channel ch of voxel k: lane (3k + ch) % 8 of register (3k + ch) / 8.
  const __m256i to_r = _mm256_setr_epi32(0, 3, 6, 1, 4, 7, 2, 5);
  const __m256i to_g = _mm256_setr_epi32(1, 4, 7, 2, 5, 0, 3, 6);
  const __m256i to_b = _mm256_setr_epi32(2, 5, 0, 3, 6, 1, 4, 7);
  const __m256i from_r = _mm256_setr_epi32(0, 3, 6, 1, 4, 7, 2, 5);
  const __m256i from_g = _mm256_setr_epi32(5, 0, 3, 6, 1, 4, 7, 2);
  const __m256i from_b = _mm256_setr_epi32(2, 5, 0, 3, 6, 1, 4, 7);
  const __m256 r_old =
      _mm256_permutevar8x32_ps(_mm256_blend_ps(_mm256_blend_ps(a, b, 0x92), c, 0x24), to_r);
  const __m256 g_old =
      _mm256_permutevar8x32_ps(_mm256_blend_ps(_mm256_blend_ps(a, b, 0x24), c, 0x49), to_g);
  const __m256 b_old =
      _mm256_permutevar8x32_ps(_mm256_blend_ps(_mm256_blend_ps(a, b, 0x49), c, 0x92), to_b);
  const __m256 r = _mm256_permutevar8x32_ps(
      fold_channel(r_old, channel_of(rgb, px, 0), w_old, w, w_sum, update), from_r);
  const __m256 g = _mm256_permutevar8x32_ps(
      fold_channel(g_old, channel_of(rgb, px, 1), w_old, w, w_sum, update), from_g);
  const __m256 bl = _mm256_permutevar8x32_ps(
      fold_channel(b_old, channel_of(rgb, px, 2), w_old, w, w_sum, update), from_b);
  _mm256_storeu_ps(color, _mm256_blend_ps(_mm256_blend_ps(r, g, 0x92), bl, 0x24));
  _mm256_storeu_ps(color + 8, _mm256_blend_ps(_mm256_blend_ps(g, r, 0x92), bl, 0x49));
  _mm256_storeu_ps(color + 16, _mm256_blend_ps(_mm256_blend_ps(r, g, 0x49), bl, 0x92));
}

/// Where a block's columns project, from the first pass of update_block_avx2: per column, each
/// lane's pixel (0 off the image), which lanes are in the image, and each lane's extent tile;
/// and the columns with a lane in the image, in (i, j) order.
struct BlockProjection {
  alignas(32) int pixel[kDim * kDim][8];
  alignas(32) int tile[kDim * kDim][8];
  alignas(32) float inside[kDim * kDim][8];
  int columns[kDim * kDim];
  int count;
};

/// The voxel centres of column (i, j) of the block, camera frame, one lane per k.
struct Column {
  __m256 x, y, z;
};

__attribute__((target("avx2"))) inline Column column_of(const float base[3], const FrameKernel& f,
                                                        int i, int j) {
  float col[3];
  column_start(base, f, i, j, col);
  return {_mm256_add_ps(_mm256_set1_ps(col[0]), _mm256_loadu_ps(f.z_steps[0])),
          _mm256_add_ps(_mm256_set1_ps(col[1]), _mm256_loadu_ps(f.z_steps[1])),
          _mm256_add_ps(_mm256_set1_ps(col[2]), _mm256_loadu_ps(f.z_steps[2]))};
}

/// First pass: projects every column to its pixels (no memory read but the frame constants).
__attribute__((target("avx2"))) void project_block(const float base[3], const FrameKernel& f,
                                                   BlockProjection& p) {
  const __m256 zero = _mm256_setzero_ps(), half = _mm256_set1_ps(0.5f);
  const __m256 minus_half = _mm256_set1_ps(-0.5f), one = _mm256_set1_ps(1.0f);
  const __m256 width = _mm256_set1_ps(float(f.width)), height = _mm256_set1_ps(float(f.height));
  const __m256i width_i = _mm256_set1_epi32(f.width), height_i = _mm256_set1_epi32(f.height);
  const __m256 fx = _mm256_set1_ps(f.fx), fy = _mm256_set1_ps(f.fy);
  const __m256 cx = _mm256_set1_ps(f.cx), cy = _mm256_set1_ps(f.cy);
  const __m256i tile_cols = _mm256_set1_epi32(f.tile_cols);
  p.count = 0;
  for (int i = 0; i < kDim; ++i) {
    for (int j = 0; j < kDim; ++j) {
      const Column c = column_of(base, f, i, j);
      const __m256 in_front = _mm256_cmp_ps(c.z, zero, _CMP_GT_OQ);
      if (!_mm256_movemask_ps(in_front)) continue;
      const __m256 inv_z = _mm256_div_ps(one, c.z);
      const __m256 u = _mm256_add_ps(_mm256_mul_ps(_mm256_mul_ps(fx, c.x), inv_z), cx);
      const __m256 v = _mm256_add_ps(_mm256_mul_ps(_mm256_mul_ps(fy, c.y), inv_z), cy);
      __m256 inside = _mm256_and_ps(
          _mm256_and_ps(in_front, _mm256_and_ps(_mm256_cmp_ps(u, minus_half, _CMP_GE_OQ),
                                                _mm256_cmp_ps(u, width, _CMP_LT_OQ))),
          _mm256_and_ps(_mm256_cmp_ps(v, minus_half, _CMP_GE_OQ),
                        _mm256_cmp_ps(v, height, _CMP_LT_OQ)));
      if (!_mm256_movemask_ps(inside)) continue;
      // Lanes outside the image are zeroed before the conversion, whose result is then defined.
      const __m256i ui = _mm256_cvttps_epi32(_mm256_and_ps(_mm256_add_ps(u, half), inside));
      const __m256i vi = _mm256_cvttps_epi32(_mm256_and_ps(_mm256_add_ps(v, half), inside));
      const __m256i in_image =
          _mm256_and_si256(_mm256_cmpgt_epi32(width_i, ui), _mm256_cmpgt_epi32(height_i, vi));
      inside = _mm256_and_ps(inside, _mm256_castsi256_ps(in_image));
      const int n = i * kDim + j;
      _mm256_store_si256(reinterpret_cast<__m256i*>(p.pixel[n]),
                         _mm256_and_si256(_mm256_add_epi32(_mm256_mullo_epi32(vi, width_i), ui),
                                          _mm256_castps_si256(inside)));
      _mm256_store_si256(
          reinterpret_cast<__m256i*>(p.tile[n]),
          _mm256_add_epi32(_mm256_mullo_epi32(_mm256_srli_epi32(vi, kExtentTileShift), tile_cols),
                           _mm256_srli_epi32(ui, kExtentTileShift)));
      _mm256_store_ps(p.inside[n], inside);
      p.columns[p.count++] = n;
    }
  }
}

/// Seed eq. (4)-(6) for the 8 voxels of a column starting at voxel n0, measured as `sdf` with
/// weights w at pixels px; lanes not in `update` keep their values (fold_in's operations).
__attribute__((target("avx2"))) inline void fold_column(const BlockBuffers& b, const FrameKernel& f,
                                                        int n0, const int px[8], __m256 sdf,
                                                        __m256 w, __m256 update) {
  const __m256 w_old = _mm256_loadu_ps(b.weight + n0);
  const __m256 w_sum = _mm256_add_ps(w_old, w);
  const __m256 tsdf = _mm256_min_ps(sdf, _mm256_set1_ps(f.truncation));
  const __m256 d_old = _mm256_loadu_ps(b.distance + n0);
  const __m256 d_new =
      _mm256_div_ps(_mm256_add_ps(_mm256_mul_ps(d_old, w_old), _mm256_mul_ps(tsdf, w)), w_sum);
  _mm256_storeu_ps(b.distance + n0, _mm256_blendv_ps(d_old, d_new, update));
  _mm256_storeu_ps(
      b.weight + n0,
      _mm256_blendv_ps(w_old, _mm256_min_ps(w_sum, _mm256_set1_ps(f.max_weight)), update));
  if (b.color) update_colors(b.color + 3 * std::size_t(n0), f.rgb, px, w_old, w, w_sum, update);
}

/// Columns between a column's plane prefetch and its plane loads: 4 and 6 were the fastest of 0,
/// 2, 4, 6 and 8 on sevenscenes.
constexpr int kPrefetchAhead = 4;

/// Asks for the cache lines of the planes and noise shares of a column's pixels ahead of their
/// use: the plane loads are what the kernel waits on (a 4.9 MB table read in no cache-friendly
/// order), and the shares' gather would wait likewise. The 8 shares of a column mostly lie on
/// one line: the first and last lanes' lines are asked for.
__attribute__((target("avx2"))) inline void prefetch_planes(const float* planes,
                                                            const float* shares, const int px[8]) {
  for (int k = 0; k < 8; ++k) {
    _mm_prefetch(reinterpret_cast<const char*>(planes + 4 * std::size_t(px[k])), _MM_HINT_T0);
  }
  _mm_prefetch(reinterpret_cast<const char*>(shares + std::size_t(px[0])), _MM_HINT_T0);
  _mm_prefetch(reinterpret_cast<const char*>(shares + std::size_t(px[7])), _MM_HINT_T0);
}

}  // namespace

void finish_frame_kernel(FrameKernel& f) {
  for (int c = 0; c < 3; ++c) {
    for (int k = 0; k < kDim; ++k) f.z_steps[c][k] = f.step_z[c] * float(k);
  }
}

void update_block_scalar(const BlockBuffers& b, const FrameKernel& f) {
  const PixelPlanes& pl = *f.planes;
  const float inv_trunc_minus_voxel = 1.0f / (f.truncation - f.voxel_size);
  const float width = float(f.width), height = float(f.height);
  float base[3];
  block_base(b, f, base);
  for (int i = 0; i < kDim; ++i) {
    for (int j = 0; j < kDim; ++j) {
      float col[3];
      column_start(base, f, i, j, col);
      std::uint64_t bits = 0;
      for (int k = 0; k < kDim; ++k) {
        const float x = col[0] + f.z_steps[0][k], y = col[1] + f.z_steps[1][k],
                    z = col[2] + f.z_steps[2][k];
        if (!(z > 0)) continue;
        const float inv_z = 1.0f / z;
        const float u = f.fx * x * inv_z + f.cx, v = f.fy * y * inv_z + f.cy;
        if (!(u >= -0.5f && u < width && v >= -0.5f && v < height)) continue;
        const int ui = int(u + 0.5f), vi = int(v + 0.5f);
        if (ui >= f.width || vi >= f.height) continue;
        const int tile = (vi >> kExtentTileShift) * f.tile_cols + (ui >> kExtentTileShift);
        const int p = vi * f.width + ui;
        const float* plane = pl.plane.data() + 4 * std::size_t(p);
        const float along_ray = plane[0] * x + plane[1] * y + plane[2] * z + plane[3];
        if (!(along_ray >= -f.truncation) || (!f.carve && !(along_ray <= f.truncation))) continue;
        const float cosine =
            f.point_to_plane
                ? 1.0f / std::sqrt(plane[0] * plane[0] + plane[1] * plane[1] + plane[2] * plane[2])
                : 1.0f;
        const float sdf = along_ray * cosine;
        if (f.neg_behind_limit && !(sdf >= f.neg_behind_limit[tile])) continue;
        float w = f.grazing_weight ? grazing_factor(cosine, f.noise_share[p]) : 1.0f;
        if (f.inverse_square) {
          const float d = f.depth[p];
          w = w * (1.0f / (d * d));
          // Voxblox's drop-off behind the surface: full weight down to -voxel, 0 at -truncation.
          if (sdf < -f.voxel_size) w = w * ((f.truncation + sdf) * inv_trunc_minus_voxel);
        }
        if (!(w > 0)) continue;
        const int n = (i << 6) | (j << 3) | k;
        const float w_old = b.weight[n];
        fold_in(b, f, n, sdf, w);
        if (b.color) fold_in_color(b, f, n, w_old, w, w_old + w, p);
        bits |= std::uint64_t(1) << k;
      }
      b.active[i] |= bits << (8 * j);
    }
  }
}

__attribute__((target("avx2"))) void update_block_avx2(const BlockBuffers& b,
                                                       const FrameKernel& f) {
  const float* planes = f.planes->plane.data();
  const float inv_trunc_minus_voxel = 1.0f / (f.truncation - f.voxel_size);
  const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.0f);
  const __m256 trunc = _mm256_set1_ps(f.truncation), minus_trunc = _mm256_set1_ps(-f.truncation);
  const __m256 minus_voxel = _mm256_set1_ps(-f.voxel_size);
  const __m256 drop_scale = _mm256_set1_ps(inv_trunc_minus_voxel);
  float base[3];
  block_base(b, f, base);
  BlockProjection proj;
  project_block(base, f, proj);
  for (int q = 0; q < std::min(kPrefetchAhead, proj.count); ++q) {
    prefetch_planes(planes, f.noise_share, proj.pixel[proj.columns[q]]);
  }
  for (int q = 0; q < proj.count; ++q) {
    if (q + kPrefetchAhead < proj.count) {
      prefetch_planes(planes, f.noise_share, proj.pixel[proj.columns[q + kPrefetchAhead]]);
    }
    const int n = proj.columns[q], i = n / kDim, j = n % kDim;
    const Column c = column_of(base, f, i, j);
    const int* px = proj.pixel[n];
    __m256 nx, ny, nz, off;
    load_planes(planes, px, nx, ny, nz, off);
    const __m256 along_ray =
        _mm256_add_ps(_mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(nx, c.x), _mm256_mul_ps(ny, c.y)),
                                    _mm256_mul_ps(nz, c.z)),
                      off);
    __m256 band = _mm256_and_ps(_mm256_load_ps(proj.inside[n]),
                                _mm256_cmp_ps(along_ray, minus_trunc, _CMP_GE_OQ));
    if (!f.carve) band = _mm256_and_ps(band, _mm256_cmp_ps(along_ray, trunc, _CMP_LE_OQ));
    if (!_mm256_movemask_ps(band)) continue;
    const __m256 cosine =
        f.point_to_plane
            ? _mm256_div_ps(one, _mm256_sqrt_ps(_mm256_add_ps(
                                     _mm256_add_ps(_mm256_mul_ps(nx, nx), _mm256_mul_ps(ny, ny)),
                                     _mm256_mul_ps(nz, nz))))
            : one;
    const __m256 sdf = _mm256_mul_ps(along_ray, cosine);
    if (f.neg_behind_limit) {
      // Only lanes in the band are gathered: the others may be off the image.
      const __m256i tile = _mm256_load_si256(reinterpret_cast<const __m256i*>(proj.tile[n]));
      const __m256 limit = _mm256_mask_i32gather_ps(zero, f.neg_behind_limit, tile, band, 4);
      band = _mm256_and_ps(band, _mm256_cmp_ps(sdf, limit, _CMP_GE_OQ));
    }
    const __m256i pixel = _mm256_load_si256(reinterpret_cast<const __m256i*>(px));
    __m256 w = one;
    if (f.grazing_weight) {
      w = grazing_factor(cosine, _mm256_mask_i32gather_ps(zero, f.noise_share, pixel, band, 4));
    }
    if (f.inverse_square) {
      const __m256 d = _mm256_mask_i32gather_ps(one, f.depth, pixel, band, 4);
      w = _mm256_mul_ps(w, _mm256_div_ps(one, _mm256_mul_ps(d, d)));
      const __m256 dropped = _mm256_mul_ps(w, _mm256_mul_ps(_mm256_add_ps(trunc, sdf), drop_scale));
      w = _mm256_blendv_ps(w, dropped, _mm256_cmp_ps(sdf, minus_voxel, _CMP_LT_OQ));
    }
    const __m256 update = _mm256_and_ps(band, _mm256_cmp_ps(w, zero, _CMP_GT_OQ));
    const int bits = _mm256_movemask_ps(update);
    if (!bits) continue;
    fold_column(b, f, (i << 6) | (j << 3), px, sdf, w, update);
    b.active[i] |= std::uint64_t(bits) << (8 * j);
  }
}

bool cpu_has_avx2() { return __builtin_cpu_supports("avx2"); }

}  // namespace mm::tsdf::detail
