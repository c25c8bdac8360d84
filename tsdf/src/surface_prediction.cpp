// Ray marching through the distance grid (surface_prediction.h). The march steps by the distance
// the grid itself states is free: a voxel of distance d > 0 has no surface within d of its
// centre, so a point within one voxel of that centre has none within d - voxel, and the ray
// advances by that (at least half a voxel, so that it always advances). Within a voxel of the
// surface it samples the distance trilinearly (where all eight voxels around the point were
// observed) and steps by that distance, then refines the bracketed crossing by secant steps.
// Where nothing was observed it advances by half the truncation: the observed band in front of a
// surface is up to a truncation deep along the optical axis, but where the surface is oblique
// its voxels are those within the truncation along the axis and across it, which can leave
// less than a truncation of it along a ray (a step of one truncation crossed it on a plane 40
// degrees off the view).

#include "multimesh/tsdf/surface_prediction.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <stdexcept>

#include "multimesh/tsdf/vdb_grids.h"

namespace mm::tsdf {
namespace {

using Accessor = openvdb::FloatGrid::ConstAccessor;

// Secant steps refining a bracketed crossing: the field is near linear across a voxel, so three
// steps leave float rounding.
constexpr int kSecantSteps = 3;

class RayMarch {
 public:
  RayMarch(const TsdfVolume& volume, const Eigen::Vector3d& origin)
      : distance_(volume.grids().distance->getConstAccessor()),
        start_(origin / volume.options().voxel_size),
        voxel_(volume.options().voxel_size),
        truncation_(volume.options().truncation),
        min_depth_(std::max(volume.options().min_depth, 1e-3)),
        max_depth_(volume.options().max_depth) {}

  // Depth of the first positive-to-negative crossing along origin + z * direction (direction's
  // camera z is 1, so z is the depth) within [near, far] and the volume's depth range, or 0.
  float cast(const Eigen::Vector3d& direction, double near = 0,
             double far = std::numeric_limits<double>::infinity()) {
    step_ = direction / voxel_;
    length_per_z_ = direction.norm();
    const double length_per_z = length_per_z_;
    const double max_depth = std::min(max_depth_, far);
    double z = std::max(min_depth_, near);
    // The last sample in front of the surface, and whether it is a trilinear one.
    double front_z = 0, front_d = 0;
    bool in_front = false, front_is_trilinear = false;
    while (z <= max_depth) {
      // No block holds this point: skip the empty block (or the empty 128^3 node above it).
      const double exit_z = empty_node_exit(z);
      float nearest_d = 0;
      if (exit_z > z || !nearest(z, nearest_d)) {
        // In front of a surface and within a voxel of it, then unobserved space: the band behind
        // this surface is thinner than the step (bound_behind_band); the crossing is here.
        if (in_front && front_d < voxel_) return float(front_z + front_d / length_per_z);
        in_front = false;
        z = exit_z > z ? exit_z : z + 0.5 * truncation_ / length_per_z;
        continue;
      }
      // Far from the surface the nearest voxel is enough to step by; within a voxel of it,
      // trilinear samples (exact on a plane) find the crossing.
      const std::optional<double> fine =
          nearest_d < voxel_ ? trilinear(z) : std::optional<double>();
      const double d = fine ? *fine : double(nearest_d);
      if (d <= 0) {
        if (!in_front) return 0.0f;  // behind a surface seen from the back, or never from the front
        // Both ends of the bracket as trilinear samples where they can be, for the secant.
        const std::optional<double> front = front_is_trilinear ? front_d : trilinear(front_z);
        const std::optional<double> back = fine ? d : trilinear(z);
        if (front && back && *front > 0 && *back <= 0) return crossing(front_z, *front, z, *back);
        return float(front_z + (z - front_z) * front_d / (front_d - d));
      }
      in_front = true;
      front_z = z;
      front_d = d;
      front_is_trilinear = bool(fine);
      // A trilinear distance is the point's own distance to the surface, never more than the
      // distance along the ray; the nearest voxel's may be up to a voxel more than the point's.
      z += std::max(fine ? d : d - voxel_, 0.5 * voxel_) / length_per_z;
    }
    return 0.0f;
  }

 private:
  using Leaf = openvdb::FloatTree::LeafNodeType;
  using Node1 = openvdb::FloatTree::RootNodeType::ChildNodeType::ChildNodeType;

  // The ray in index space: start_ + z * step_ at depth z.
  Eigen::Vector3d index_at(double z) const { return start_ + z * step_; }

  static openvdb::Coord nearest_voxel(const Eigen::Vector3d& x) {
    return openvdb::Coord(int(std::floor(x.x() + 0.5)), int(std::floor(x.y() + 0.5)),
                          int(std::floor(x.z() + 0.5)));
  }

  // Where the ray leaves the node of `dim` voxels a side whose origin is `node_origin`: voxel i
  // spans [i - 0.5, i + 0.5) in index space.
  double node_exit(double z, const openvdb::Coord& node_origin, int dim) const {
    double exit = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a) {
      if (step_[a] == 0) continue;
      const double face = step_[a] > 0 ? node_origin[a] + dim - 0.5 : node_origin[a] - 0.5;
      exit = std::min(exit, (face - start_[a]) / step_[a]);
    }
    // A hundredth of a voxel past the face, so that the next lookup is in the next node.
    return std::max(exit, z) + 0.01 * voxel_ / length_per_z_;
  }

  // The depth at which the ray leaves the empty leaf or level-1 node around the point at depth
  // z, or z itself where a leaf holds the point.
  double empty_node_exit(double z) {
    const openvdb::Coord ijk = nearest_voxel(index_at(z));
    if (distance_.probeConstLeaf(ijk)) return z;
    if (!distance_.template probeConstNode<Node1>(ijk)) {
      return node_exit(z, ijk & ~(Node1::DIM - 1), int(Node1::DIM));
    }
    return node_exit(z, ijk & ~(Leaf::DIM - 1), int(Leaf::DIM));
  }

  // The distance of the voxel nearest to the point at depth z, if it was observed.
  bool nearest(double z, float& d) { return distance_.probeValue(nearest_voxel(index_at(z)), d); }

  // Trilinear distance at depth z, if all eight voxels around the point were observed.
  std::optional<double> trilinear(double z) {
    const Eigen::Vector3d x = index_at(z);
    const Eigen::Vector3d base = x.array().floor();
    const Eigen::Vector3d f = x - base;
    const openvdb::Coord b(int(base.x()), int(base.y()), int(base.z()));
    double sum = 0;
    for (int corner = 0; corner < 8; ++corner) {
      const int dx = corner & 1, dy = (corner >> 1) & 1, dz = (corner >> 2) & 1;
      float d = 0;
      if (!distance_.probeValue(b.offsetBy(dx, dy, dz), d)) return std::nullopt;
      const double weight =
          (dx ? f.x() : 1 - f.x()) * (dy ? f.y() : 1 - f.y()) * (dz ? f.z() : 1 - f.z());
      sum += weight * double(d);
    }
    return sum;
  }

  // The zero between z0 (distance d0 > 0) and z1 (d1 <= 0), by secant steps on trilinear
  // samples.
  float crossing(double z0, double d0, double z1, double d1) {
    for (int step = 0; step < kSecantSteps && d1 < 0; ++step) {
      const double z = z0 + (z1 - z0) * d0 / (d0 - d1);
      const std::optional<double> d = trilinear(z);
      if (!d) return float(z);
      if (*d > 0) {
        z0 = z, d0 = *d;
      } else {
        z1 = z, d1 = *d;
      }
    }
    return float(z0 + (z1 - z0) * d0 / (d0 - d1));
  }

  // Observed voxels are the active ones, in all three grids alike (vdb_grids.h): the distance
  // grid alone answers both questions.
  Accessor distance_;
  Eigen::Vector3d start_, step_ = Eigen::Vector3d::Zero();
  double length_per_z_ = 1;  ///< ray length per unit of depth
  double voxel_, truncation_, min_depth_, max_depth_;
};

/// Every pixel's ray cast over the whole depth range or, where `measured` has a depth z, over
/// [z - window, z + window].
DepthImage cast_rays(const TsdfVolume& volume, const PinholeCamera& camera,
                     const Pose& T_world_camera, const DepthImage* measured, double window) {
  DepthImage depth(camera.width, camera.height, 0.0f);
  const Eigen::Matrix3d R = T_world_camera.linear();
  tbb::parallel_for(tbb::blocked_range<int>(0, camera.height), [&](const auto& rows) {
    RayMarch march(volume, T_world_camera.translation());
    for (int v = rows.begin(); v < rows.end(); ++v) {
      for (int u = 0; u < camera.width; ++u) {
        const double z = measured ? measured->at(u, v) : 0.0;
        const Eigen::Vector3d direction = R * camera.unproject(u, v, 1.0);
        depth.at(u, v) =
            z > 0 ? march.cast(direction, z - window, z + window) : march.cast(direction);
      }
    }
  });
  return depth;
}

}  // namespace

DepthImage predict_depth(const TsdfVolume& volume, const PinholeCamera& camera,
                         const Pose& T_world_camera) {
  return cast_rays(volume, camera, T_world_camera, nullptr, 0);
}

DepthImage predict_depth_near(const TsdfVolume& volume, const PinholeCamera& camera,
                              const Pose& T_world_camera, const DepthImage& measured,
                              double window) {
  if (measured.width != camera.width || measured.height != camera.height) {
    throw std::invalid_argument(
        "predict_depth_near: the measured depth is not of the camera's size");
  }
  return cast_rays(volume, camera, T_world_camera, &measured, window);
}

}  // namespace mm::tsdf
