#include "multimesh/registration/icp.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <vector>

#include "point_to_plane.h"

namespace mm::registration {
namespace {

using detail::Pair;

bool usable(float z, const IcpOptions& o) { return z >= o.min_depth && z <= o.max_depth; }

/// Halves the resolution: each output depth is the mean of the valid depths of its 2 x 2 block
/// that agree with the block's nearest one (so an occlusion edge is not averaged into a surface
/// that is not there). Pixel centres are at integer coordinates, so cx' = (cx - 1/2) / 2.
void halve(DepthImage& depth, PinholeCamera& camera, const IcpOptions& o) {
  DepthImage half(depth.width / 2, depth.height / 2, 0.0f);
  for (int v = 0; v < half.height; ++v) {
    for (int u = 0; u < half.width; ++u) {
      float zs[4] = {depth.at(2 * u, 2 * v), depth.at(2 * u + 1, 2 * v), depth.at(2 * u, 2 * v + 1),
                     depth.at(2 * u + 1, 2 * v + 1)};
      float nearest = 0;
      for (float z : zs)
        if (usable(z, o) && (nearest == 0 || z < nearest)) nearest = z;
      if (nearest == 0) continue;
      double sum = 0;
      int n = 0;
      for (float z : zs) {
        if (usable(z, o) && z - nearest <= o.max_relative_depth_jump * nearest) {
          sum += z;
          ++n;
        }
      }
      half.at(u, v) = float(sum / n);
    }
  }
  depth = std::move(half);
  camera.width = depth.width;
  camera.height = depth.height;
  camera.fx /= 2;
  camera.fy /= 2;
  camera.cx = (camera.cx - 0.5) / 2;
  camera.cy = (camera.cy - 0.5) / 2;
}

/// The normal of the least-squares plane through the window's points on the centre's surface:
/// the eigenvector of their covariance with the smallest eigenvalue. Single pixel differences
/// would be dominated by depth noise (a few millimetres against a pixel footprint of 1 cm).
Eigen::Vector3d fit_normal(const DepthImage& depth, const PinholeCamera& camera, int u, int v,
                           const IcpOptions& o) {
  const float zc = depth.at(u, v);
  const int r = o.normal_radius;
  // The window's sums of x, y, z and of their six distinct products, accumulated as scalars: the
  // normals are most of a registration's time, and a 3 x 3 outer product per point does 9
  // multiplications where 6 are distinct.
  double sx = 0, sy = 0, sz = 0, sxx = 0, sxy = 0, sxz = 0, syy = 0, syz = 0, szz = 0;
  int n = 0;
  const double max_jump = o.max_relative_depth_jump * zc;
  for (int y = std::max(v - r, 0); y <= std::min(v + r, depth.height - 1); ++y) {
    const float* row = &depth.at(0, y);
    for (int x = std::max(u - r, 0); x <= std::min(u + r, depth.width - 1); ++x) {
      const float z = row[x];
      if (!usable(z, o) || std::abs(z - zc) > max_jump) continue;
      const Eigen::Vector3d p = camera.unproject(x, y, z);
      sx += p.x();
      sy += p.y();
      sz += p.z();
      sxx += p.x() * p.x();
      sxy += p.x() * p.y();
      sxz += p.x() * p.z();
      syy += p.y() * p.y();
      syz += p.y() * p.z();
      szz += p.z() * p.z();
      ++n;
    }
  }
  // Fewer than half the window: an edge or a speckle, whose plane is not to be trusted.
  if (2 * n < (2 * r + 1) * (2 * r + 1)) return Eigen::Vector3d::Zero();
  const Eigen::Vector3d mean = Eigen::Vector3d(sx, sy, sz) / n;
  Eigen::Matrix3d covariance;
  covariance << sxx, sxy, sxz, sxy, syy, syz, sxz, syz, szz;
  covariance = covariance / n - mean * mean.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver;
  solver.computeDirect(covariance);
  Eigen::Vector3d normal = solver.eigenvectors().col(0);
  const Eigen::Vector3d centre = camera.unproject(u, v, zc);
  return normal.dot(centre) > 0 ? Eigen::Vector3d(-normal) : normal;
}

/// A depth frame (halved down to max_width), its points, and unit normals facing the camera
/// fitted where first asked for: the pairing looks up a fraction of the target's pixels and the
/// source's samples are a quarter of its pixels, so fitting every pixel would triple the cost. Not
/// thread-safe (one registration runs on one thread).
class SurfaceMap {
 public:
  SurfaceMap(DepthImage depth, PinholeCamera camera, const IcpOptions& o) : options_(o) {
    DepthFrame reduced = reduced_for_registration(std::move(depth), camera, o);
    depth_ = std::move(reduced.depth);
    camera_ = reduced.camera;
    // Not filled: a normal is written before its state says it is there. Fresh zeroed pages
    // were 40 % of a registration's time when every pixel's point and normal were stored.
    normals_.resize(std::size_t(depth_.width) * depth_.height);
    state_.assign(normals_.size(), kUnknown);
  }

  const PinholeCamera& camera() const { return camera_; }
  std::size_t index(int u, int v) const { return std::size_t(v) * camera_.width + u; }
  /// The pixel's point in the camera frame (its depth is usable: has_normal said so).
  Eigen::Vector3d point(std::size_t i) const {
    const int u = int(i % camera_.width), v = int(i / camera_.width);
    return camera_.unproject(u, v, depth_.at(u, v));
  }
  /// False where the pixel has no depth or no trustworthy plane.
  bool has_normal(std::size_t i) const {
    if (state_[i] == kUnknown) {
      const int u = int(i % camera_.width), v = int(i / camera_.width);
      Eigen::Vector3d n = Eigen::Vector3d::Zero();
      if (usable(depth_.at(u, v), options_)) n = fit_normal(depth_, camera_, u, v, options_);
      normals_[i] = n;
      state_[i] = n.isZero() ? kNone : kFitted;
    }
    return state_[i] == kFitted;
  }
  const Eigen::Vector3d& normal(std::size_t i) const { return normals_[i]; }

 private:
  enum State : std::uint8_t { kUnknown, kNone, kFitted };
  IcpOptions options_;
  DepthImage depth_;
  PinholeCamera camera_;
  mutable std::vector<Eigen::Vector3d> normals_;
  mutable std::vector<std::uint8_t> state_;
};

/// The target pixel (its index) that a point q in the target frame projects onto, nearest pixel,
/// or nothing behind the camera or outside the image.
std::optional<std::size_t> target_pixel(const SurfaceMap& target, const Eigen::Vector3d& q) {
  if (q.z() <= 0) return std::nullopt;
  const PinholeCamera& cam = target.camera();
  const Eigen::Vector2d px = cam.project(q);
  const int u = int(std::lround(px.x())), v = int(std::lround(px.y()));
  if (u < 0 || v < 0 || u >= cam.width || v >= cam.height) return std::nullopt;
  return target.index(u, v);
}

/// Pairs every sample with the target point it projects onto (nearest pixel), within the gate and
/// with normals that agree. `pairs` is refilled, so its memory serves every iteration.
void associate(const SurfaceMap& target, const SurfaceMap& source,
               const std::vector<std::size_t>& samples, const Pose& T, double gate,
               double min_normal_cos, std::vector<Pair>& pairs) {
  pairs.clear();
  for (std::size_t i : samples) {
    const Eigen::Vector3d q = T * source.point(i);
    const std::optional<std::size_t> pixel = target_pixel(target, q);
    if (!pixel) continue;
    const std::size_t t = *pixel;
    if (!target.has_normal(t)) continue;
    const Eigen::Vector3d p = target.point(t);
    const Eigen::Vector3d& n = target.normal(t);
    if ((q - p).squaredNorm() > gate * gate) continue;
    const Eigen::Vector3d source_n = T.linear() * source.normal(i);
    if (source_n.dot(n) < min_normal_cos) continue;
    pairs.push_back({q, n, n.dot(q - p), q.z(), source_n});
  }
}

/// The share of `samples` that T puts in front of the target's measured surface by more than
/// `gate`, along the target camera's rays.
double free_space_violation(const SurfaceMap& target, const SurfaceMap& source,
                            const std::vector<std::size_t>& samples, const Pose& T, double gate) {
  if (samples.empty()) return 0.0;
  std::size_t violations = 0;
  for (std::size_t i : samples) {
    const Eigen::Vector3d q = T * source.point(i);
    const std::optional<std::size_t> pixel = target_pixel(target, q);
    if (!pixel) continue;
    const double seen = target.point(*pixel).z();
    if (seen > 0 && q.z() < seen - gate) ++violations;
  }
  return double(violations) / double(samples.size());
}

}  // namespace

DepthFrame reduced_for_registration(DepthImage depth, PinholeCamera camera,
                                    const IcpOptions& options) {
  while (depth.width > options.max_width && depth.width >= 2 && depth.height >= 2)
    halve(depth, camera, options);
  return {std::move(depth), camera};
}

IcpResult refine_relative_pose(const DepthView& target, const DepthView& source,
                               const Pose& T_target_source, const IcpOptions& options) {
  for (const DepthView* view : {&target, &source}) {
    const DepthImage& d = view->depth;
    const PinholeCamera& c = view->camera;
    if (d.width != c.width || d.height != c.height) {
      throw std::invalid_argument("refine_relative_pose: a depth image is " +
                                  std::to_string(d.width) + "x" + std::to_string(d.height) +
                                  ", its camera " + std::to_string(c.width) + "x" +
                                  std::to_string(c.height));
    }
  }
  const SurfaceMap target_map(target.depth, target.camera, options);
  const SurfaceMap source_map(source.depth, source.camera, options);
  std::vector<std::size_t> samples;
  const int stride = std::max(options.source_stride, 1);
  for (int v = 0; v < source_map.camera().height; v += stride) {
    for (int u = 0; u < source_map.camera().width; u += stride) {
      if (source_map.has_normal(source_map.index(u, v))) samples.push_back(source_map.index(u, v));
    }
  }

  const double min_normal_cos = std::cos(options.max_normal_angle_deg * M_PI / 180.0);
  detail::IterationSettings settings;
  settings.max_iterations = options.max_iterations;
  settings.initial_gate = options.initial_gate;
  settings.final_gate = options.final_gate;
  settings.gate_shrink = options.gate_shrink;
  settings.convergence = options.convergence;
  settings.solve = {options.tukey_scales, options.prior_translation_sigma,
                    options.prior_rotation_sigma, options.residual_correlation};
  IcpResult result =
      detail::iterate(T_target_source, samples.size(), settings,
                      [&](const Pose& T, double gate, std::vector<Pair>& pairs) {
                        associate(target_map, source_map, samples, T, gate, min_normal_cos, pairs);
                      });
  result.free_space_violation = free_space_violation(target_map, source_map, samples,
                                                     result.T_target_source, options.final_gate);
  return result;
}

}  // namespace mm::registration
