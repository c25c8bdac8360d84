#include "visibility.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>

namespace mm::deform {
namespace {

// A coarse depth image of the simplified mesh seen from one camera. Z-buffer coordinates: cell
// (i, j) covers image pixels [i*s - 0.5, (i+1)*s - 0.5), so its centre is at (x + 0.5) / s - 0.5
// = i for image coordinate x.
class CoarseDepthBuffer {
 public:
  CoarseDepthBuffer(const PinholeCamera& camera, int downsample)
      : camera_(camera),
        scale_(1.0 / downsample),
        width_((camera.width + downsample - 1) / downsample),
        height_((camera.height + downsample - 1) / downsample),
        depth_(static_cast<std::size_t>(width_) * height_,
               std::numeric_limits<double>::infinity()) {}

  Eigen::Vector2d to_cell(const Eigen::Vector3d& p) const {
    const Eigen::Vector2d uv = camera_.project(p);
    return {(uv.x() + 0.5) * scale_ - 0.5, (uv.y() + 0.5) * scale_ - 0.5};
  }

  /// Rasterises a triangle given in the camera frame; all corners must be in front (z > 0).
  /// Depth is interpolated as 1/z, which is linear in image space under perspective.
  void rasterise(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c) {
    const Eigen::Vector2d pa = to_cell(a), pb = to_cell(b), pc = to_cell(c);
    const double area = edge(pa, pb, pc);
    if (std::abs(area) < 1e-12) return;
    const int x0 = std::max(0, static_cast<int>(std::ceil(std::min({pa.x(), pb.x(), pc.x()}))));
    const int x1 =
        std::min(width_ - 1, static_cast<int>(std::floor(std::max({pa.x(), pb.x(), pc.x()}))));
    const int y0 = std::max(0, static_cast<int>(std::ceil(std::min({pa.y(), pb.y(), pc.y()}))));
    const int y1 =
        std::min(height_ - 1, static_cast<int>(std::floor(std::max({pa.y(), pb.y(), pc.y()}))));
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const Eigen::Vector2d p(x, y);
        const double wa = edge(pb, pc, p) / area;
        const double wb = edge(pc, pa, p) / area;
        const double wc = 1.0 - wa - wb;
        if (wa < 0 || wb < 0 || wc < 0) continue;
        const double z = 1.0 / (wa / a.z() + wb / b.z() + wc / c.z());
        double& stored = depth_[static_cast<std::size_t>(y) * width_ + x];
        stored = std::min(stored, z);
      }
    }
  }

  /// Depth of the nearest surface at the cell holding pixel coordinates of `p` (infinity if none).
  double depth_at(const Eigen::Vector3d& p) const {
    const Eigen::Vector2d cell = to_cell(p);
    const int x = std::clamp(static_cast<int>(std::lround(cell.x())), 0, width_ - 1);
    const int y = std::clamp(static_cast<int>(std::lround(cell.y())), 0, height_ - 1);
    return depth_[static_cast<std::size_t>(y) * width_ + x];
  }

 private:
  static double edge(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& p) {
    return (b.x() - a.x()) * (p.y() - a.y()) - (b.y() - a.y()) * (p.x() - a.x());
  }

  const PinholeCamera& camera_;
  double scale_;
  int width_;
  int height_;
  std::vector<double> depth_;
};

std::vector<std::uint32_t> nodes_seen_from(const ControlNodes& nodes, const Pose& T_odom_camera,
                                           const PinholeCamera& camera,
                                           const VisibilityOptions& options) {
  const Pose T_camera_odom = T_odom_camera.inverse();
  std::vector<Eigen::Vector3d> in_camera(nodes.positions.size());
  for (std::size_t k = 0; k < nodes.positions.size(); ++k) {
    in_camera[k] = T_camera_odom * nodes.positions[k];
  }

  CoarseDepthBuffer buffer(camera, options.downsample);
  for (const auto& t : nodes.triangles) {
    const Eigen::Vector3d& a = in_camera[t[0]];
    const Eigen::Vector3d& b = in_camera[t[1]];
    const Eigen::Vector3d& c = in_camera[t[2]];
    // Triangles crossing the near plane are left out rather than clipped: an occluder missed
    // only lets a node through that a keyframe would not have seen, never hides a seen one.
    if (a.z() < options.min_depth || b.z() < options.min_depth || c.z() < options.min_depth) {
      continue;
    }
    buffer.rasterise(a, b, c);
  }

  std::vector<std::uint32_t> seen;
  for (std::size_t k = 0; k < in_camera.size(); ++k) {
    const Eigen::Vector3d& p = in_camera[k];
    if (p.z() < options.min_depth || p.z() > options.max_depth) continue;
    const Eigen::Vector2d uv = camera.project(p);
    if (!camera.contains(uv.x(), uv.y())) continue;
    if (p.z() > buffer.depth_at(p) + options.occlusion_tolerance) continue;
    seen.push_back(static_cast<std::uint32_t>(k));
  }
  return seen;
}

}  // namespace

std::vector<std::vector<std::uint32_t>> observed_nodes(const ControlNodes& nodes,
                                                       const std::vector<Pose>& T_odom_camera,
                                                       const PinholeCamera& camera,
                                                       const VisibilityOptions& options,
                                                       Progress* progress) {
  std::vector<std::vector<std::uint32_t>> seen(T_odom_camera.size());
  // Batches keep the progress report on this thread; each pose's result is its own slot.
  constexpr std::size_t kBatch = 64;
  for (std::size_t first = 0; first < T_odom_camera.size(); first += kBatch) {
    const std::size_t last = std::min(first + kBatch, T_odom_camera.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(first, last, 1),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                        for (std::size_t i = range.begin(); i < range.end(); ++i) {
                          seen[i] = nodes_seen_from(nodes, T_odom_camera[i], camera, options);
                        }
                      });
    if (progress != nullptr) progress->advance(last - first);
  }
  return seen;
}

}  // namespace mm::deform
