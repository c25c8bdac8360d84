#pragma once
// A truncated signed distance field (TSDF) of one robot's map, held sparsely in OpenVDB grids
// (distance, weight, colour) behind this small interface; see docs/fusion.md.

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <memory>

#include "multimesh/data/camera.h"
#include "multimesh/data/image.h"
#include "multimesh/data/pose.h"

namespace mm::tsdf {

/// How much one observation of a voxel counts.
enum class Weighting {
  kConstant,  ///< every observation weighs 1 (KinectFusion, Open3D)
  /// Voxblox: 1 / z^2 for the measured depth z, and behind the surface (sdf < -voxel) a linear
  /// drop-off that reaches 0 at -truncation, since points behind a surface are less certain.
  kInverseSquareDepth,
};

/// What a voxel's distance to a measured surface is taken to be.
enum class Distance {
  /// Along the voxel's ray: (depth - z) times the ray length per unit z (Open3D, Voxblox). On an
  /// oblique ray this overestimates |sdf| by 1 / cos(angle between ray and surface normal).
  kProjective,
  /// To the tangent plane through the pixel's 3D point, its normal estimated from the
  /// neighbouring pixels (central differences, one-sided at depth jumps larger than the
  /// truncation; the projective distance where no neighbour is on the same surface). Exact for
  /// planes, second-order error on curved surfaces.
  kPointToPlane,
};

struct TsdfOptions {
  double voxel_size = 0.02;     ///< metres
  double truncation = 0.08;     ///< metres; distances are clamped to [-truncation, truncation]
  double max_weight = 10000.0;  ///< the accumulated weight is capped here (Voxblox's value)
  double min_depth = 0.1;  ///< metres; nearer measurements are ignored (0 is always a missing one)
  double max_depth = 4.0;  ///< metres; farther measurements are ignored
  Weighting weighting = Weighting::kConstant;
  Distance distance = Distance::kPointToPlane;
  /// With kPointToPlane: a measurement's weight is multiplied by the cosine c between its ray and
  /// the estimated normal (grazing normals are the least reliable), and by the variance a
  /// head-on view of the pixel would have over the variance of this one's distance along the
  /// normal. Depth noise of deviation sigma (measured in the pixel's 4 x 4 tile) moves the point
  /// by c sigma ray along the normal; the footprint adds d^2 / (12 fx fy) at any angle. So on
  /// noise-free frames grazing views count c, and where the depth noise dominates up to 1 / c:
  /// their noise lies mostly along the surface (grazing_factor in voxel_update.cpp).
  bool grazing_weight = true;
  /// Also update voxels of the touched blocks that lie more than `truncation` in front of the
  /// surface (to +truncation), as Open3D and Voxblox's voxel carving do. Off by default: a grazing
  /// ray then adds +truncation just outside a surface while the matching voxels just inside fall
  /// below -truncation and are skipped, which pulls the zero crossing inward (7 mm on a 30 cm
  /// sphere at 2 cm voxels); updating only the band [-truncation, truncation] keeps it symmetric.
  bool carve_free_space = false;
  /// Bound the band behind the surface, per pixel, by how far the visible surface extends
  /// sideways: a pixel updates no voxel deeper than clamp(L, least, truncation) behind its
  /// surface, L being a lower bound of its lateral distance (metres, at its depth) to the nearest
  /// place where its surface visibly ends: a hole without depth, or the near side of a depth jump
  /// larger than the truncation (an edge whose surface is nearer than the pixel's by more than
  /// that is an occluder's, and is ignored). Scattered dropouts and the image border end nothing.
  /// `least` is min_behind_band_voxels * voxel_size or three deviations of the depth noise
  /// measured around the pixel (second differences of its 4 x 4 tile's depths), the larger: a
  /// band cut inside the noise drops the deeper part of the scatter and biases the averaged
  /// distance positive. Without that floor, the far scene of the fusion suite (3-8 m, a
  /// time-of-flight camera's noise, 2 cm voxels) fused at 6.6 mm mean error against 1.3 mm
  /// without the bound, since noise spikes passed for depth jumps all over its far walls; with
  /// it, 1.3 mm.
  /// Why: where a convex edge is a silhouette, the rays through the visible face leave the
  /// object again no earlier than L behind it; without the bound, the voxels beyond the
  /// turned-away face are marked inside and, averaged with the views that see that face, make
  /// every convex edge bulge outward (the 26-view test box: 23 mm, 1.15 voxel; with it 1.3 mm).
  bool bound_behind_band = true;
  /// The least depth behind the surface a pixel still updates with bound_behind_band, in voxels.
  /// Measured on the test box: worst edge vertex 1.3 mm for 0 to 0.4, 3.8 mm at 0.5, 8.9 mm at 1
  /// (the voxels beyond the turned-away face within this depth keep their wrong sign). Near a
  /// silhouette, a single view then leaves the deeper voxels to other views.
  double min_behind_band_voxels = 0.25;
  bool integrate_color = true;
  /// Side, in pixels (1 to 16), of the image tiles the block search bounds: each tile's frustum
  /// between its depths -+ truncation gives the blocks (one piece per cluster of depths across
  /// an occluding edge), so every pixel counts whatever the value; larger tiles mean fewer,
  /// slightly wider pieces. 8 rather than 4 on sevenscenes: a quarter of the tiles for 11 % more
  /// blocks (781 against 705 a frame), and the faster of 4, 6, 8, 12 and 16.
  int block_search_stride = 8;
  /// Fuse every k-th pixel of each row and column (1 <= k <= 8), or 0: choose k from the camera,
  /// the largest at which a voxel at max_depth still spans two kept pixels, floor(voxel_size *
  /// min(fx, fy) / (2 max_depth)), from 1 to 8. Each voxel is measured against one pixel, the one
  /// it projects to, so where a voxel spans many pixels most are never read, but every pixel
  /// still costs the per-pixel passes. The chosen k measures each voxel against a pixel at most
  /// a quarter of a voxel sideways from its own. 640 x 480 (fx 525) at 1 cm and max_depth 1.2 m:
  /// k = 2; at 2 cm and 4 m, or 1 cm and 4 m: k = 1, every pixel.
  int pixel_step = 0;
  /// Use the AVX2 voxel kernel where the CPU has it. The scalar kernel gives bit-identical grids;
  /// this switch exists to check that.
  bool use_simd = true;
};

/// One voxel's state.
struct Voxel {
  float distance = 0;                               ///< metres, in [-truncation, truncation]
  float weight = 0;                                 ///< 0: never observed
  Eigen::Vector3f color = Eigen::Vector3f::Zero();  ///< RGB in [0, 255]
};

/// What one integrate() call did.
struct IntegrationStats {
  std::size_t valid_pixels = 0;    ///< pixels read (pixel_step) with a depth in range
  std::size_t blocks_touched = 0;  ///< 8^3 voxel blocks updated
  std::size_t blocks_created = 0;  ///< of those, new ones
};

class TsdfVolume {
 public:
  /// Throws std::invalid_argument for a non-positive voxel size or truncation, or a depth range
  /// that is empty.
  explicit TsdfVolume(const TsdfOptions& options = {});
  ~TsdfVolume();
  TsdfVolume(TsdfVolume&&) noexcept;
  TsdfVolume& operator=(TsdfVolume&&) noexcept;

  /// Fuses one depth frame (metres, 0 = none), with its colour if `color_or_null` is given and
  /// colour integration is on, seen by `camera` at `T_world_camera`. Projective update: each voxel
  /// centre of the touched blocks is projected to its nearest pixel, its distance to that pixel's
  /// surface is measured (see Distance), and distance, weight and colour take weighted running
  /// averages.
  /// Uses every TBB thread; the result does not depend on their number. Throws
  /// std::invalid_argument if the images do not have the camera's size.
  IntegrationStats integrate(const DepthImage& depth, const ColorImage* color_or_null,
                             const PinholeCamera& camera, const Pose& T_world_camera);

  const TsdfOptions& options() const;
  /// Voxels observed at least once.
  std::size_t active_voxels() const;
  /// Allocated 8^3 blocks.
  std::size_t blocks() const;
  /// Bytes held by the grids (OpenVDB's own count over the three trees).
  std::size_t memory_bytes() const;
  /// The voxel with integer index `index`, whose centre is at index * voxel_size in the world.
  Voxel voxel(const Eigen::Vector3i& index) const;
  /// A hash of every block's position, active voxels and values, for identity checks (tests).
  std::uint64_t content_hash() const;

  struct Grids;  ///< the OpenVDB grids, defined in vdb_grids.h (for meshing/ only)
  const Grids& grids() const { return *grids_; }

 private:
  /// integrate() on the pixels kept (pixel_step), `camera` being theirs.
  IntegrationStats integrate_pixels(const DepthImage& depth, const ColorImage* color,
                                    const PinholeCamera& camera, const Pose& T_world_camera);
  struct Scratch;  ///< per-frame working memory kept between frames (tsdf_volume.cpp)
  TsdfOptions options_;
  std::unique_ptr<Grids> grids_;
  std::unique_ptr<Scratch> scratch_;
};

}  // namespace mm::tsdf
