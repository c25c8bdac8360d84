#pragma once
// The anchor of bench_render: the same mesh as an Embree scene, cast one ray at a time with
// rtcIntersect1 in a plain loop over the pixels, row blocks on the TBB pool as the ray caster's
// packets are. It measures what render/ray_caster.cpp's 8-ray packets gain over the simplest
// correct use of Embree. Also the consistency pass written the same plain way over it.

#include <cstddef>
#include <memory>
#include <vector>

#include "multimesh/data/camera.h"
#include "multimesh/data/dataset.h"
#include "multimesh/data/image.h"
#include "multimesh/data/mesh.h"
#include "multimesh/data/pose.h"
#include "multimesh/data/trajectory.h"
#include "multimesh/render/consistency.h"
#include "multimesh/render/ray_caster.h"

namespace mm::bench {

class SingleRayCaster {
 public:
  /// Builds and commits the scene with the ray caster's build quality for `use`.
  explicit SingleRayCaster(const TriangleMesh& mesh,
                           render::SceneUse use = render::SceneUse::kManyViews);
  ~SingleRayCaster();
  SingleRayCaster(const SingleRayCaster&) = delete;
  SingleRayCaster& operator=(const SingleRayCaster&) = delete;

  /// z-depth per pixel centre, 0 where the ray hits nothing.
  DepthImage render_depth(const PinholeCamera& camera, const Pose& T_world_camera) const;

 private:
  struct Scene;
  std::unique_ptr<Scene> scene_;
};

/// A map and the robot's poses in its frame, for the plain pass.
struct SingleRayView {
  const SingleRayCaster* map = nullptr;
  const Trajectory* poses = nullptr;
};

/// What the plain pass finds: per view, the pooled residuals and each frame's statistics.
struct SingleRayPassResult {
  std::vector<render::ResidualHistogram> residuals;
  std::vector<std::vector<render::DepthResidualStats>> frames;
};

/// The consistency pass as a plain loop: every `every`-th frame read with its colour, one after
/// the other, each view's map cast one ray at a time from the frame's pose (poses from the first
/// view read, as render::consistency_pass), depth residuals pooled per view and summed up per
/// frame. No pictures.
SingleRayPassResult single_ray_consistency_pass(const RobotRecording& robot,
                                                const std::vector<SingleRayView>& views,
                                                std::size_t every);

}  // namespace mm::bench
