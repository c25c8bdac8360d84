#pragma once
// The surface model odometry tracks against (odometry/surface_model.h), held as a TSDF of tsdf/
// and rendered by its surface prediction: KinectFusion's model, fed with the tracked frames at
// the tracking resolution.

#include <memory>

#include "multimesh/odometry/odometry.h"
#include "multimesh/odometry/surface_model.h"

namespace mm::pipeline {

struct TrackingModelOptions {
  /// Voxel edge (metres). The tracked frames are 320 pixels wide (fx about 290 for a 525 px
  /// Kinect): a pixel spans 3.4 mm at 1 m and 1 cm at 3 m.
  double voxel_size = 0.01;
  /// Truncation in voxels: the band must hold the depth noise (Kinect v1: about 1.5 cm at 3 m).
  double truncation_voxels = 4.0;
  /// Throws InputError naming the option out of range.
  void check() const;
};

/// A TSDF surface model (weights constant per observation, point-to-plane distances, no colour)
/// over the depth range the odometry tracks (`tracking`'s min_depth and max_depth).
std::shared_ptr<odometry::SurfaceModel> make_tsdf_tracking_model(
    const TrackingModelOptions& options, const odometry::OdometryOptions& tracking);

}  // namespace mm::pipeline
