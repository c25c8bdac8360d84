#pragma once
// Every k-th pixel of a frame, where a voxel spans many pixels (internal to tsdf/).

#include "multimesh/data/camera.h"
#include "multimesh/data/image.h"
#include "multimesh/tsdf/tsdf_volume.h"

namespace mm::tsdf::detail {

/// The step k between the pixels fusion reads (TsdfOptions::pixel_step; 0 chooses it): the
/// largest k at which a voxel at max_depth still spans two of the kept pixels,
/// floor(voxel_size * min(fx, fy) / (2 max_depth)), at least 1 and at most kMaxPixelStep.
int pixel_step(const TsdfOptions& options, const PinholeCamera& camera);
constexpr int kMaxPixelStep = 8;

/// The camera whose pixel (u, v) is pixel (k u, k v) of `camera`: focal lengths and principal
/// point divided by k, ceil(width / k) x ceil(height / k) pixels.
PinholeCamera camera_with_step(const PinholeCamera& camera, int k);

/// Pixels (k u, k v) of `image`, sized for camera_with_step (no averaging: a mean across a depth
/// edge would be a depth nobody measured).
template <typename T, int C>
void keep_every_kth_pixel(const Image<T, C>& image, int k, Image<T, C>& kept) {
  const int w = (image.width + k - 1) / k, h = (image.height + k - 1) / k;
  if (kept.width != w || kept.height != h) kept = Image<T, C>::uninitialized(w, h);
  for (int v = 0; v < h; ++v) {
    const T* row = image.pixel(0, k * v);
    T* out = kept.pixel(0, v);
    for (int u = 0; u < w; ++u) {
      for (int c = 0; c < C; ++c) out[C * u + c] = row[C * k * u + c];
    }
  }
}

}  // namespace mm::tsdf::detail
