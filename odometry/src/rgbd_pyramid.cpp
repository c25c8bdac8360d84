#include "rgbd_pyramid.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "multimesh/odometry/odometry.h"

namespace mm::odometry {
namespace {

// Neighbouring depths further apart than this share of the nearer are on different surfaces: a
// 2x2 average or a normal across them would invent a surface in between.
constexpr float kMaxRelativeDepthJump = 0.05f;

template <typename Body>
void for_rows(int height, Body body) {
  tbb::parallel_for(tbb::blocked_range<int>(0, height), [&](const tbb::blocked_range<int>& rows) {
    for (int v = rows.begin(); v < rows.end(); ++v) body(v);
  });
}

// The camera of an image averaged down 2x2: pixel centres move with the halving.
PinholeCamera halved(const PinholeCamera& c) {
  PinholeCamera h = c;
  h.width = c.width / 2;
  h.height = c.height / 2;
  h.fx = c.fx / 2;
  h.fy = c.fy / 2;
  h.cx = (c.cx + 0.5) / 2 - 0.5;
  h.cy = (c.cy + 0.5) / 2 - 0.5;
  return h;
}

// 2x2 blocks: the mean of the valid depths on the nearest one's surface (others are behind it).
DepthImage halve_depth(const DepthImage& depth) {
  DepthImage out(depth.width / 2, depth.height / 2, 0.0f);
  for_rows(out.height, [&](int v) {
    for (int u = 0; u < out.width; ++u) {
      float z[4] = {depth.at(2 * u, 2 * v), depth.at(2 * u + 1, 2 * v), depth.at(2 * u, 2 * v + 1),
                    depth.at(2 * u + 1, 2 * v + 1)};
      float nearest = 0;
      for (float d : z) {
        if (d > 0 && (nearest == 0 || d < nearest)) nearest = d;
      }
      float sum = 0;
      int n = 0;
      for (float d : z) {
        if (d > 0 && d - nearest <= kMaxRelativeDepthJump * nearest) sum += d, ++n;
      }
      out.at(u, v) = n > 0 ? sum / n : 0.0f;
    }
  });
  return out;
}

Image<float> halve_intensity(const Image<float>& image) {
  Image<float> out(image.width / 2, image.height / 2, 0.0f);
  for_rows(out.height, [&](int v) {
    for (int u = 0; u < out.width; ++u) {
      out.at(u, v) = 0.25f * (image.at(2 * u, 2 * v) + image.at(2 * u + 1, 2 * v) +
                              image.at(2 * u, 2 * v + 1) + image.at(2 * u + 1, 2 * v + 1));
    }
  });
  return out;
}

Image<float> intensity_of(const ColorImage& color) {
  Image<float> out(color.width, color.height, 0.0f);
  for_rows(color.height, [&](int v) {
    for (int u = 0; u < color.width; ++u) {
      const std::uint8_t* p = color.pixel(u, v);
      out.at(u, v) = (0.299f * p[0] + 0.587f * p[1] + 0.114f * p[2]) / 255.0f;
    }
  });
  return out;
}

void compute_points(PyramidLevel& level) {
  const PinholeCamera& c = level.camera;
  level.points.assign(std::size_t(c.width) * c.height, Eigen::Vector3f::Zero());
  for_rows(c.height, [&](int v) {
    for (int u = 0; u < c.width; ++u) {
      const float z = level.depth.at(u, v);
      if (z > 0) level.points[std::size_t(v) * c.width + u] = c.unproject(u, v, z).cast<float>();
    }
  });
}

// Points averaged over a (2r+1)^2 window of the centre's surface: depth noise of a centimetre
// (Kinect v1 at 3 m) is the size of the pixel spacing there, so differences of raw neighbours
// would give normals tens of degrees off.
std::vector<Eigen::Vector3f> smoothed_points(const PyramidLevel& level, int r) {
  const int w = level.camera.width, h = level.camera.height;
  std::vector<Eigen::Vector3f> out(level.points.size(), Eigen::Vector3f::Zero());
  for_rows(h, [&](int v) {
    for (int u = 0; u < w; ++u) {
      const Eigen::Vector3f& p = level.points[std::size_t(v) * w + u];
      if (p.z() == 0) continue;
      Eigen::Vector3f sum = Eigen::Vector3f::Zero();
      int n = 0;
      for (int dv = std::max(0, v - r); dv <= std::min(h - 1, v + r); ++dv) {
        for (int du = std::max(0, u - r); du <= std::min(w - 1, u + r); ++du) {
          const Eigen::Vector3f& q = level.points[std::size_t(dv) * w + du];
          if (q.z() > 0 && std::abs(q.z() - p.z()) <= kMaxRelativeDepthJump * p.z()) sum += q, ++n;
        }
      }
      out[std::size_t(v) * w + u] = sum / float(n);
    }
  });
  return out;
}

// Normal from the cross product of the horizontal and vertical central differences of the
// smoothed points (KinectFusion), when all four neighbours lie on the centre's surface.
void compute_normals(PyramidLevel& level, const std::vector<Eigen::Vector3f>& points) {
  const int w = level.camera.width, h = level.camera.height;
  level.normals.assign(std::size_t(w) * h, Eigen::Vector3f::Zero());
  for_rows(h, [&](int v) {
    if (v == 0 || v == h - 1) return;
    for (int u = 1; u < w - 1; ++u) {
      const std::size_t i = std::size_t(v) * w + u;
      const Eigen::Vector3f& p = points[i];
      if (p.z() == 0) continue;
      const Eigen::Vector3f* n4[4] = {&points[i - 1], &points[i + 1], &points[i - w],
                                      &points[i + w]};
      bool same_surface = true;
      for (const Eigen::Vector3f* q : n4) {
        same_surface &= q->z() > 0 && std::abs(q->z() - p.z()) <= kMaxRelativeDepthJump * p.z();
      }
      if (!same_surface) continue;
      const Eigen::Vector3d du = (*n4[1] - *n4[0]).cast<double>();
      const Eigen::Vector3d dv = (*n4[3] - *n4[2]).cast<double>();
      Eigen::Vector3d n = du.cross(dv);
      const double norm = n.norm();
      if (norm <= 0) continue;
      n /= norm;
      if (n.dot(p.cast<double>()) > 0) n = -n;
      level.normals[i] = n.cast<float>();
    }
  });
}

void compute_gradients(PyramidLevel& level) {
  const Image<float>& I = level.intensity;
  level.gradient_u = Image<float>(I.width, I.height, 0.0f);
  level.gradient_v = Image<float>(I.width, I.height, 0.0f);
  for_rows(I.height, [&](int v) {
    if (v == 0 || v == I.height - 1) return;
    for (int u = 1; u < I.width - 1; ++u) {
      level.gradient_u.at(u, v) = 0.5f * (I.at(u + 1, v) - I.at(u - 1, v));
      level.gradient_v.at(u, v) = 0.5f * (I.at(u, v + 1) - I.at(u, v - 1));
    }
  });
}

}  // namespace

PyramidLevel finest_level(const Frame& frame, const PinholeCamera& camera,
                          const OdometryOptions& options) {
  PyramidLevel finest;
  finest.camera = camera;
  finest.depth = frame.depth;
  // Out-of-range depths are dropped before averaging, so that none leaks into a coarser level.
  for (float& z : finest.depth.data) {
    if (!(z >= options.min_depth && z <= options.max_depth)) z = 0;
  }
  const bool use_color = options.photometric && frame.color &&
                         frame.color->width == frame.depth.width &&
                         frame.color->height == frame.depth.height;
  if (use_color) finest.intensity = intensity_of(*frame.color);
  while (finest.camera.width > options.max_width && finest.camera.width >= 2) {
    finest.camera = halved(finest.camera);
    finest.depth = halve_depth(finest.depth);
    if (use_color) finest.intensity = halve_intensity(finest.intensity);
  }
  return finest;
}

RgbdPyramid pyramid_from(PyramidLevel finest, int levels) {
  const bool use_color = !finest.intensity.empty();
  RgbdPyramid pyramid;
  pyramid.levels.push_back(std::move(finest));
  for (int l = 1; l < levels; ++l) {
    const PyramidLevel& finer = pyramid.levels.back();
    PyramidLevel coarser;
    coarser.camera = halved(finer.camera);
    coarser.depth = halve_depth(finer.depth);
    if (use_color) coarser.intensity = halve_intensity(finer.intensity);
    pyramid.levels.push_back(std::move(coarser));
  }
  for (PyramidLevel& level : pyramid.levels) {
    compute_points(level);
    // The smoothed points are the vertices too: Kinect v1 depth is quantised in disparity (steps
    // of 1 cm at 2 m), and terraces fixed to the sensor pull raw point-to-plane pairs towards
    // no motion (KinectFusion bilateral-filters its depth for the same reason).
    std::vector<Eigen::Vector3f> smoothed = smoothed_points(level, 2);
    compute_normals(level, smoothed);
    level.points = std::move(smoothed);
    if (use_color) compute_gradients(level);
  }
  for (const Eigen::Vector3f& p : pyramid.levels[0].points) pyramid.valid_points += p.z() > 0;
  return pyramid;
}

RgbdPyramid build_pyramid(const Frame& frame, const PinholeCamera& camera,
                          const OdometryOptions& options, int levels) {
  return pyramid_from(finest_level(frame, camera, options), levels);
}

}  // namespace mm::odometry
