#pragma once
// What a robot's frames can be tracked against besides their keyframe's own depth: a model of the
// surface seen so far in the current segment, fed with every tracked frame and rendered at a pose.
// odometry/ defines only this interface; a TSDF behind it is the fusion stage's (pipeline/
// tracking_model.h), so that odometry knows nothing of the stages after it.

#include "multimesh/data/camera.h"
#include "multimesh/data/image.h"
#include "multimesh/data/pose.h"

namespace mm::odometry {

class SurfaceModel {
 public:
  virtual ~SurfaceModel() = default;
  /// Forgets everything: a new segment's poses are not tied to the old one's.
  virtual void clear() = 0;
  /// Adds a tracked frame's depth (metres, 0 = none) seen by `camera` at `T_world_camera`.
  virtual void integrate(const DepthImage& depth, const PinholeCamera& camera,
                         const Pose& T_world_camera) = 0;
  /// The depth `camera` would measure of the model at `T_world_camera`: where `measured` (a depth
  /// image of the camera's size) has a depth, the model's surface within `window` of it; 0 where
  /// the model has none there. Must not depend on the thread count.
  virtual DepthImage predict_depth(const PinholeCamera& camera, const Pose& T_world_camera,
                                   const DepthImage& measured, double window) const = 0;
};

}  // namespace mm::odometry
