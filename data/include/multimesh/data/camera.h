#pragma once
// Pinhole camera with the optical frame of dataset-format.md: x right, y down, z forward.

#include <Eigen/Core>
#include <array>

namespace mm {

struct PinholeCamera {
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;
  /// Raw 16-bit depth value / depth_scale = metres.
  double depth_scale = 1000.0;
  /// Lens distortion of the recorded images, OpenCV's model (k1, k2, p1, p2, k3); all zero for
  /// images that need none. The images are undistorted as they are read (undistortion.h), so
  /// every stage sees the pinhole camera above.
  std::array<double, 5> distortion{};
  bool distorted() const {
    for (double c : distortion) {
      if (c != 0) return true;
    }
    return false;
  }

  /// Point in the camera frame seen at pixel (u, v) (pixel centres at integer coordinates) at
  /// z-depth z.
  Eigen::Vector3d unproject(double u, double v, double z) const {
    return {(u - cx) * z / fx, (v - cy) * z / fy, z};
  }
  /// Pixel coordinates of a camera-frame point with z > 0.
  Eigen::Vector2d project(const Eigen::Vector3d& p) const {
    return {fx * p.x() / p.z() + cx, fy * p.y() / p.z() + cy};
  }
  bool contains(double u, double v) const {
    return u >= -0.5 && v >= -0.5 && u < width - 0.5 && v < height - 0.5;
  }
  bool valid() const { return width > 0 && height > 0 && fx > 0 && fy > 0 && depth_scale > 0; }
  /// The camera of every k-th pixel of each row and column (keep_every_kth_pixel): its pixel
  /// (u, v) is pixel (k u, k v) of this one, so focal lengths and principal point divide by k;
  /// ceil(width / k) x ceil(height / k) pixels.
  PinholeCamera every_kth_pixel(int k) const {
    PinholeCamera kept = *this;
    kept.width = (width + k - 1) / k;
    kept.height = (height + k - 1) / k;
    kept.fx = fx / k;
    kept.fy = fy / k;
    kept.cx = cx / k;
    kept.cy = cy / k;
    return kept;
  }
};

}  // namespace mm
