#pragma once
// Which control nodes each keyframe observes (the links of the third term of eq. 11).

#include <cstdint>
#include <vector>

#include "control_nodes.h"
#include "multimesh/data/camera.h"
#include "multimesh/data/pose.h"
#include "multimesh/data/progress.h"

namespace mm::deform {

struct VisibilityOptions {
  double min_depth = 0.1;
  double max_depth = 5.0;
  /// Image pixels per z-buffer cell along each axis.
  int downsample = 8;
  /// A node counts as seen if it is at most this far behind the z-buffer's surface (the
  /// simplified mesh only approximates the surface within about a grid cell).
  double occlusion_tolerance = 0.5;
};

/// For each pose T_odom_camera, the sorted indices of the nodes that lie in the camera's frustum
/// between the depths and are not hidden behind the simplified mesh `nodes.triangles` (a z-buffer
/// rasterised at 1/downsample of the image resolution). Runs in parallel over the poses; the
/// result does not depend on the thread count. `progress`, if given, advances per pose.
std::vector<std::vector<std::uint32_t>> observed_nodes(const ControlNodes& nodes,
                                                       const std::vector<Pose>& T_odom_camera,
                                                       const PinholeCamera& camera,
                                                       const VisibilityOptions& options,
                                                       Progress* progress = nullptr);

}  // namespace mm::deform
