#pragma once
// Off-screen OpenGL rasterisation of a triangle mesh (OSMesa today; the interface hides the back
// end so that EGL surfaceless can replace it when Mesa drops OSMesa). For overview pictures and as
// an independent check of the ray caster.

#include <memory>
#include <vector>

#include "multimesh/data/camera.h"
#include "multimesh/data/image.h"
#include "multimesh/data/mesh.h"
#include "multimesh/data/pose.h"

namespace mm::render {

struct RasterView {
  ColorImage color;  ///< vertex colours with a head-light (ambient + diffuse), background black
  DepthImage depth;  ///< z-depth from the z-buffer, metres; 0 where nothing was drawn
};

struct RasterOptions {
  double near_m = 0.05;   ///< near clipping plane (z-depth)
  double far_m = 100.0;   ///< far clipping plane (z-depth)
  double ambient = 0.35;  ///< share of the colour lit regardless of orientation
  /// Skip triangles seen from behind (winding counter-clockwise = front, as TriangleMesh says): a
  /// room seen from outside then shows its inside, like a doll's house.
  bool cull_back_faces = false;
};

/// Holds one off-screen GL context and the mesh uploaded to it. Not thread-safe: use one Rasterizer
/// per thread. Throws std::runtime_error if no off-screen context can be created.
class Rasterizer {
 public:
  explicit Rasterizer(const TriangleMesh& mesh, RasterOptions options = {});
  ~Rasterizer();
  Rasterizer(const Rasterizer&) = delete;
  Rasterizer& operator=(const Rasterizer&) = delete;

  /// The vertex colours replaced by `colors` (one per vertex, or none for a mesh's uniform grey;
  /// std::invalid_argument otherwise), the geometry kept: pictures of one mesh in several
  /// colourings share one context and upload.
  void set_colors(const std::vector<Rgb8>& colors);

  /// Any image size the GL implementation allows (llvmpipe: up to 16384 x 16384).
  RasterView render(const PinholeCamera& camera, const Pose& T_world_camera);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Camera poses for overview pictures of a mesh: looking at the centre of its bounding box.
struct OverviewView {
  PinholeCamera camera;
  Pose T_world_camera;
};
/// `count` views on a circle around the mesh, `elevation_deg` above its horizontal mid-plane, far
/// enough that the whole bounding box is in view. `up` is the world's up direction.
std::vector<OverviewView> orbit_views(const TriangleMesh& mesh, int width, int height, int count,
                                      double elevation_deg = 35.0,
                                      const Eigen::Vector3d& up = Eigen::Vector3d::UnitZ());
/// Straight down along -up onto the bounding box, whole box in view.
OverviewView top_down_view(const TriangleMesh& mesh, int width, int height,
                           const Eigen::Vector3d& up = Eigen::Vector3d::UnitZ());

/// A camera pose at `eye` looking at `target`, with image "up" as close to `up` as possible.
Pose look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target, const Eigen::Vector3d& up);

}  // namespace mm::render
