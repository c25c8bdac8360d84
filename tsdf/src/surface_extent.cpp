// Per-tile bound of the band behind the surface (surface_extent.h).

#include "surface_extent.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace mm::tsdf::detail {
namespace {

/// Chamfer 3-4 weights: 3 per axial step, 4 per diagonal one. d / 3 overestimates the Euclidean
/// distance by at most sqrt(10) / 3 = 1.0541 (at a slope of 1/3) and never underestimates it by
/// more than 6 %.
constexpr int kAxial = 3, kDiagonal = 4;
constexpr double kChamferOverestimate = 1.0540925533894598;  // sqrt(10) / 3
constexpr int kFar = 1 << 24;

/// Two-pass chamfer distance (in units of kAxial per tile) from every tile to the nearest edge
/// tile, and that edge tile's nearest depth. Serial and tiny: 160 x 120 tiles for 640 x 480.
struct Nearest {
  int distance;
  float source_z;
};

void chamfer_distance(const PixelPlanes& planes, std::vector<Nearest>& d) {
  const int cols = planes.tile_cols, rows = planes.tile_rows;
  d.resize(planes.tile_edge.size());
  for (std::size_t t = 0; t < d.size(); ++t) {
    d[t] = planes.tile_edge[t] ? Nearest{0, planes.tile_z_min[t]} : Nearest{kFar, 0.0f};
  }
  auto at = [&](int c, int r) -> Nearest& { return d[std::size_t(r) * std::size_t(cols) + c]; };
  auto relax = [&](Nearest& best, int c, int r, int step) {
    const Nearest& n = at(c, r);
    if (n.distance + step < best.distance) best = {n.distance + step, n.source_z};
  };
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c) {
      Nearest& best = at(c, r);
      if (c > 0) relax(best, c - 1, r, kAxial);
      if (r > 0) {
        relax(best, c, r - 1, kAxial);
        if (c > 0) relax(best, c - 1, r - 1, kDiagonal);
        if (c + 1 < cols) relax(best, c + 1, r - 1, kDiagonal);
      }
    }
  }
  for (int r = rows - 1; r >= 0; --r) {
    for (int c = cols - 1; c >= 0; --c) {
      Nearest& best = at(c, r);
      if (c + 1 < cols) relax(best, c + 1, r, kAxial);
      if (r + 1 < rows) {
        relax(best, c, r + 1, kAxial);
        if (c + 1 < cols) relax(best, c + 1, r + 1, kDiagonal);
        if (c > 0) relax(best, c - 1, r + 1, kDiagonal);
      }
    }
  }
}

}  // namespace

void compute_behind_limits(const PixelPlanes& planes, const PinholeCamera& camera,
                           const TsdfOptions& options, std::vector<float>& neg_limit) {
  std::vector<Nearest> d;
  chamfer_distance(planes, d);
  neg_limit.resize(d.size());
  const double tile = kExtentTile;
  // Any two pixels of two tiles whose centres are D tiles apart are at least
  // D * tile - (tile - 1) * sqrt(2) pixels apart.
  const double corner = (tile - 1) * std::sqrt(2.0);
  const double metres_per_pixel_at_unit_depth = 1.0 / std::max(camera.fx, camera.fy);
  const double hi = options.truncation;
  const double lo = std::min(options.min_behind_band_voxels * options.voxel_size, hi);
  const float jump = float(options.truncation);
  for (std::size_t t = 0; t < d.size(); ++t) {
    // An edge whose surface is nearer than this tile's by more than the jump is an occluder's:
    // this tile's surface goes on behind it.
    if (d[t].distance >= kFar || planes.tile_z_min[t] - d[t].source_z > jump) {
      neg_limit[t] = -float(hi);
      continue;
    }
    const double tiles = double(d[t].distance) / kAxial / kChamferOverestimate;
    const double pixels = std::max(0.0, tiles * tile - corner);
    const double z = std::min<double>(planes.tile_z_min[t], options.max_depth);
    const double lateral = pixels * z * metres_per_pixel_at_unit_depth;
    neg_limit[t] = -float(std::clamp(lateral, lo, hi));
  }
}

}  // namespace mm::tsdf::detail
