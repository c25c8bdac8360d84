#pragma once
// KinectFusion's surface prediction: the depth image a camera would measure of the surface a
// TSDF holds, found by marching each pixel's ray to the first zero crossing from in front.

#include "multimesh/data/camera.h"
#include "multimesh/data/image.h"
#include "multimesh/data/pose.h"
#include "multimesh/tsdf/tsdf_volume.h"

namespace mm::tsdf {

/// Depth (metres along the optical axis) of the first crossing from positive to negative
/// distance along each pixel's ray within the volume's [min_depth, max_depth], 0 where the ray
/// meets none: it leaves the observed band, starts behind a surface (a back face or a voxel
/// never seen from the front), or reaches max_depth. The crossing is interpolated linearly
/// between trilinear samples on both sides of it. Parallel over rows; every pixel is computed
/// alone, so the image does not depend on the thread count.
DepthImage predict_depth(const TsdfVolume& volume, const PinholeCamera& camera,
                         const Pose& T_world_camera);

/// The same, where `measured` (of the camera's size) has a depth z, over [z - window, z + window]
/// only: the model's surface near what the camera measured, 0 where there is none within the
/// window, at a fraction of the cost. A tracker pairs nothing farther apart anyway (KinectFusion's
/// association gate), and the model's surfaces far in front of a measurement are what other
/// views fused there (a silhouette's band, a surface since moved), not what this camera sees.
/// Pixels without a measurement are cast over the whole range. Throws std::invalid_argument
/// for a `measured` of another size.
DepthImage predict_depth_near(const TsdfVolume& volume, const PinholeCamera& camera,
                              const Pose& T_world_camera, const DepthImage& measured,
                              double window);

}  // namespace mm::tsdf
