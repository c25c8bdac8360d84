#pragma once
// The anchor of bench_render: the same mesh as an Embree scene, cast one ray at a time with
// rtcIntersect1 in a plain loop over the pixels, row blocks on the TBB pool as the ray caster's
// packets are. It measures what render/ray_caster.cpp's 8-ray packets gain over the simplest
// correct use of Embree.

#include <memory>

#include "multimesh/data/camera.h"
#include "multimesh/data/image.h"
#include "multimesh/data/mesh.h"
#include "multimesh/data/pose.h"

namespace mm::bench {

class SingleRayCaster {
 public:
  /// Builds and commits the scene with the ray caster's build quality (high).
  explicit SingleRayCaster(const TriangleMesh& mesh);
  ~SingleRayCaster();
  SingleRayCaster(const SingleRayCaster&) = delete;
  SingleRayCaster& operator=(const SingleRayCaster&) = delete;

  /// z-depth per pixel centre, 0 where the ray hits nothing.
  DepthImage render_depth(const PinholeCamera& camera, const Pose& T_world_camera) const;

 private:
  struct Scene;
  std::unique_ptr<Scene> scene_;
};

}  // namespace mm::bench
