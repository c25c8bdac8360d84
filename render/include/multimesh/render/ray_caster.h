#pragma once
// Embree ray casting of a triangle mesh from a pinhole camera: z-depth, normal, colour, triangle
// id. Embree stays inside ray_caster.cpp; this header needs only the data types.

#include <cstdint>
#include <memory>

#include "multimesh/data/camera.h"
#include "multimesh/data/image.h"
#include "multimesh/data/mesh.h"
#include "multimesh/data/pose.h"

namespace mm::render {

/// Everything one ray-cast view gives. Pixels that hit nothing have depth 0, normal (0,0,0),
/// colour (0,0,0) and triangle id -1.
struct RenderedView {
  DepthImage depth;        ///< z-depth along the optical axis, metres
  Image<float, 3> normal;  ///< unit geometric normal in the camera frame, facing the camera
  ColorImage color;        ///< vertex colours interpolated barycentrically (grey if none)
  Image<std::int32_t> triangle_id;  ///< index into the mesh's triangles, -1 = miss
};

/// What the scene is built for. Building is most of the cost when a mesh is traced from a few
/// views (the merge renders each sub-map from 4 to 11 on average): Embree's medium quality (a
/// binned SAH BVH) builds in about half the time of its high quality (spatial splits), whose
/// faster traversal pays only over many views.
enum class SceneUse { kFewViews, kManyViews };

/// Builds the Embree scene once (in the constructor) and traces any number of views from it, also
/// from several threads at once: render() is const and thread-safe.
class RayCaster {
 public:
  explicit RayCaster(const TriangleMesh& mesh, SceneUse use = SceneUse::kManyViews);
  ~RayCaster();
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;

  /// One ray per pixel centre (integer pixel coordinates, as PinholeCamera), traced in tiles over
  /// the TBB thread pool. The result does not depend on the thread count.
  RenderedView render(const PinholeCamera& camera, const Pose& T_world_camera) const;

  /// Depth only: the cheaper path for the synthetic generator and comparisons.
  DepthImage render_depth(const PinholeCamera& camera, const Pose& T_world_camera) const;

  std::size_t num_triangles() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// The view's colour lit by a head-light: colour * (ambient + (1 - ambient) |cos incidence|), so
/// that shape reads in the picture. Misses stay black.
ColorImage shaded_color(const RenderedView& view, const PinholeCamera& camera,
                        double ambient = 0.55);

}  // namespace mm::render
