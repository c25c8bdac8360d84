#pragma once
// Every k-th pixel of a frame, where a voxel spans many pixels (internal to tsdf/).

#include "multimesh/data/camera.h"
#include "multimesh/tsdf/tsdf_volume.h"

namespace mm::tsdf::detail {

/// The step k between the pixels fusion reads (TsdfOptions::pixel_step; 0 chooses it): the
/// largest k at which a voxel at max_depth still spans two of the kept pixels,
/// floor(voxel_size * min(fx, fy) / (2 max_depth)), at least 1 and at most kMaxPixelStep.
int pixel_step(const TsdfOptions& options, const PinholeCamera& camera);
constexpr int kMaxPixelStep = 8;

}  // namespace mm::tsdf::detail
