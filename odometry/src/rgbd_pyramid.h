#pragma once
// A frame prepared for tracking: per pyramid level its camera, points and normals in the camera
// frame, and its intensity with the intensity's gradient (when the frame has usable colour).

#include <Eigen/Core>
#include <vector>

#include "multimesh/data/camera.h"
#include "multimesh/data/frame.h"
#include "multimesh/data/image.h"

namespace mm::odometry {

struct OdometryOptions;

struct PyramidLevel {
  PinholeCamera camera;
  DepthImage depth;                      ///< metres; 0 = none or outside [min_depth, max_depth]
  std::vector<Eigen::Vector3f> points;   ///< row-major; z = 0 where there is no depth
  std::vector<Eigen::Vector3f> normals;  ///< unit, facing the camera; zero where none
  Image<float> intensity;                ///< 0..1; empty when the frame has no usable colour
  Image<float> gradient_u, gradient_v;   ///< d intensity / d pixel, central differences
};

struct RgbdPyramid {
  std::vector<PyramidLevel> levels;  ///< finest first
  std::size_t valid_points = 0;      ///< pixels of the finest level with a depth
  bool has_intensity() const { return !levels.empty() && !levels[0].intensity.empty(); }
};

/// The finest level's camera, depth (outside [min_depth, max_depth] dropped) and intensity: the
/// frame averaged 2x2 down to options.max_width. Points and normals are left empty.
PyramidLevel finest_level(const Frame& frame, const PinholeCamera& camera,
                          const OdometryOptions& options);

/// The pyramid of `levels` levels above a finest level's camera, depth and intensity (points,
/// normals and gradients computed here).
RgbdPyramid pyramid_from(PyramidLevel finest, int levels);

/// Averages down to options.max_width, then builds `levels` levels (each half the finer). Colour
/// of another size than the depth image is not used. Parallel over rows; deterministic.
RgbdPyramid build_pyramid(const Frame& frame, const PinholeCamera& camera,
                          const OdometryOptions& options, int levels);

}  // namespace mm::odometry
