#pragma once
// Analytic scenes for the fusion and meshing tests: depth rendered exactly by ray-shape
// intersection, and the exact distance to each shape's surface.

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "multimesh/data/camera.h"
#include "multimesh/data/image.h"
#include "multimesh/data/pose.h"

namespace mm::test {

constexpr double kNoHit = std::numeric_limits<double>::infinity();

struct Plane {
  Eigen::Vector3d normal;  // unit
  double offset;           // points x with normal . x = offset
  double ray(const Eigen::Vector3d& o, const Eigen::Vector3d& d) const {
    const double denom = normal.dot(d);
    if (std::abs(denom) < 1e-12) return kNoHit;
    const double t = (offset - normal.dot(o)) / denom;
    return t > 0 ? t : kNoHit;
  }
  double distance(const Eigen::Vector3d& p) const { return std::abs(normal.dot(p) - offset); }
};

struct Sphere {
  Eigen::Vector3d center;
  double radius;
  double ray(const Eigen::Vector3d& o, const Eigen::Vector3d& d) const {
    const Eigen::Vector3d oc = o - center;
    const double a = d.squaredNorm(), b = oc.dot(d), c = oc.squaredNorm() - radius * radius;
    const double disc = b * b - a * c;
    if (disc < 0) return kNoHit;
    const double t = (-b - std::sqrt(disc)) / a;
    return t > 0 ? t : kNoHit;
  }
  double distance(const Eigen::Vector3d& p) const { return std::abs((p - center).norm() - radius); }
};

/// Axis-aligned box.
struct Box {
  Eigen::Vector3d lo, hi;
  double ray(const Eigen::Vector3d& o, const Eigen::Vector3d& d) const {
    double t0 = 0, t1 = kNoHit;
    for (int a = 0; a < 3; ++a) {
      const double inv = 1.0 / d[a];
      double ta = (lo[a] - o[a]) * inv, tb = (hi[a] - o[a]) * inv;
      if (ta > tb) std::swap(ta, tb);
      t0 = std::max(t0, ta);
      t1 = std::min(t1, tb);
    }
    return t0 <= t1 && t0 > 0 ? t0 : kNoHit;
  }
  /// Unsigned distance to the box's surface.
  double distance(const Eigen::Vector3d& p) const {
    const Eigen::Vector3d c = 0.5 * (lo + hi), h = 0.5 * (hi - lo);
    const Eigen::Vector3d q = (p - c).cwiseAbs() - h;
    const double outside = q.cwiseMax(0.0).norm();
    const double inside = std::min(q.maxCoeff(), 0.0);
    return std::abs(outside + inside);
  }
};

inline PinholeCamera test_camera() {
  PinholeCamera c;
  c.width = 320;
  c.height = 240;
  c.fx = c.fy = 290.0;
  c.cx = 159.5;
  c.cy = 119.5;
  return c;
}

/// Camera at `eye` looking at `target` (optical z forward, y down, x right).
inline Pose look_at(const Eigen::Vector3d& eye, const Eigen::Vector3d& target,
                    const Eigen::Vector3d& up_hint = Eigen::Vector3d::UnitZ()) {
  const Eigen::Vector3d z = (target - eye).normalized();
  Eigen::Vector3d x = z.cross(up_hint);
  if (x.norm() < 1e-6) x = z.cross(Eigen::Vector3d::UnitX());
  x.normalize();
  const Eigen::Vector3d y = z.cross(x);
  Pose T = Pose::Identity();
  T.linear().col(0) = x;
  T.linear().col(1) = y;
  T.linear().col(2) = z;
  T.translation() = eye;
  return T;
}

/// z-depth of the nearest hit among `shapes` for every pixel (0 where nothing is hit).
template <typename... Shapes>
DepthImage render_depth(const PinholeCamera& camera, const Pose& T_world_camera,
                        const Shapes&... shapes) {
  DepthImage depth(camera.width, camera.height, 0.0f);
  const Eigen::Vector3d o = T_world_camera.translation();
  for (int v = 0; v < camera.height; ++v) {
    for (int u = 0; u < camera.width; ++u) {
      // A direction whose camera z is 1: the ray parameter is the z-depth.
      const Eigen::Vector3d d =
          T_world_camera.linear() *
          Eigen::Vector3d((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0);
      const double t = std::min({shapes.ray(o, d)...});
      if (t < kNoHit) depth.at(u, v) = float(t);
    }
  }
  return depth;
}

/// 26 viewpoints around `center` at `distance`: the directions to the faces, edges and corners of
/// a cube, so every surface point of a convex object is seen nearly head-on by some of them.
inline std::vector<Pose> views_around(const Eigen::Vector3d& center, double distance) {
  std::vector<Pose> poses;
  for (int x = -1; x <= 1; ++x) {
    for (int y = -1; y <= 1; ++y) {
      for (int z = -1; z <= 1; ++z) {
        if (x == 0 && y == 0 && z == 0) continue;
        const Eigen::Vector3d dir = Eigen::Vector3d(x, y, z).normalized();
        poses.push_back(look_at(center + distance * dir, center));
      }
    }
  }
  return poses;
}

}  // namespace mm::test
