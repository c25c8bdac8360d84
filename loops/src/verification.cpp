#include "verification.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "hamming.h"
#include "multimesh/data/splitmix.h"

namespace mm::loops {
namespace {

struct Nearest {
  std::uint32_t index = 0;
  int best = 257, second = 257;
};

/// For each feature of `from`, its nearest and second-nearest distance in `to`.
std::vector<Nearest> nearest_neighbours(const Keyframe& from, const Keyframe& to) {
  std::vector<Nearest> out(from.descriptors.size());
  for (std::size_t a = 0; a < from.descriptors.size(); ++a) {
    Nearest& n = out[a];
    for (std::size_t b = 0; b < to.descriptors.size(); ++b) {
      const int d = hamming(from.descriptors[a], to.descriptors[b]);
      if (d < n.best) {
        n.second = n.best;
        n.best = d;
        n.index = std::uint32_t(b);
      } else if (d < n.second) {
        n.second = d;
      }
    }
  }
  return out;
}

/// The rigid motion taking the source points of three or more matches onto their target points
/// (least squares, Umeyama 1991, without scale).
Pose fit(const Keyframe& target, const Keyframe& source, const std::vector<FeatureMatch>& matches) {
  Eigen::Matrix3Xd from(3, matches.size()), to(3, matches.size());
  for (std::size_t k = 0; k < matches.size(); ++k) {
    from.col(Eigen::Index(k)) = source.points[matches[k].source].cast<double>();
    to.col(Eigen::Index(k)) = target.points[matches[k].target].cast<double>();
  }
  Pose T = Pose::Identity();
  T.matrix() = Eigen::umeyama(from, to, false);
  return T;
}

std::vector<FeatureMatch> inliers_of(const Keyframe& target, const Keyframe& source,
                                     const std::vector<FeatureMatch>& matches, const Pose& T,
                                     double distance) {
  std::vector<FeatureMatch> inliers;
  for (const FeatureMatch& m : matches) {
    const Eigen::Vector3d q = T * source.points[m.source].cast<double>();
    if ((q - target.points[m.target].cast<double>()).squaredNorm() <= distance * distance)
      inliers.push_back(m);
  }
  return inliers;
}

/// Three source points far enough apart, and not on a line, to fix a rotation.
bool well_spread(const Keyframe& source, const FeatureMatch* sample) {
  const Eigen::Vector3d a = source.points[sample[0].source].cast<double>();
  const Eigen::Vector3d b = source.points[sample[1].source].cast<double>();
  const Eigen::Vector3d c = source.points[sample[2].source].cast<double>();
  return (b - a).cross(c - a).norm() > 0.01 * 0.01;  // twice the triangle's area, m^2
}

}  // namespace

std::vector<FeatureMatch> match_features(const Keyframe& target, const Keyframe& source,
                                         const LoopOptions& o) {
  const std::vector<Nearest> forward = nearest_neighbours(source, target);
  const std::vector<Nearest> backward = nearest_neighbours(target, source);
  std::vector<FeatureMatch> matches;
  for (std::size_t s = 0; s < forward.size(); ++s) {
    const Nearest& n = forward[s];
    if (n.best > o.max_descriptor_distance || n.best >= o.ratio * n.second) continue;
    if (backward[n.index].index != s) continue;  // mutual
    matches.push_back({n.index, std::uint32_t(s)});
  }
  return matches;
}

std::optional<RigidFit> fit_rigid_motion(const Keyframe& target, const Keyframe& source,
                                         const std::vector<FeatureMatch>& matches,
                                         const LoopOptions& o, std::uint64_t seed) {
  if (matches.size() < std::max<std::size_t>(o.min_inliers, 3)) return std::nullopt;
  std::size_t best_count = 0;
  Pose best = Pose::Identity();
  std::vector<FeatureMatch> sample(3);
  for (int it = 0; it < o.ransac_iterations; ++it) {
    for (int k = 0; k < 3; ++k) {
      const std::uint64_t r = splitmix64(seed + std::uint64_t(it) * 3 + std::uint64_t(k));
      sample[k] = matches[r % matches.size()];
    }
    if (!well_spread(source, sample.data())) continue;
    const Pose T = fit(target, source, sample);
    const std::size_t count =
        inliers_of(target, source, matches, T, o.ransac_inlier_distance_m).size();
    if (count > best_count) {
      best_count = count;
      best = T;
    }
  }
  if (best_count < o.min_inliers) return std::nullopt;
  // Refit to the consensus and recount: the sample's three points carry their own depth noise.
  const std::vector<FeatureMatch> inliers =
      inliers_of(target, source, matches, best, o.ransac_inlier_distance_m);
  RigidFit result{fit(target, source, inliers), 0};
  result.inliers =
      inliers_of(target, source, matches, result.T_target_source, o.ransac_inlier_distance_m)
          .size();
  if (result.inliers < o.min_inliers) return std::nullopt;
  return result;
}

double free_space_violation(const Keyframe& target, const Keyframe& source,
                            const Pose& T_target_source) {
  constexpr int kStride = 4;
  std::size_t seen = 0, violations = 0;
  const PinholeCamera& cam = target.camera;
  for (int v = 0; v < source.depth.height; v += kStride) {
    for (int u = 0; u < source.depth.width; u += kStride) {
      const float z = source.depth.at(u, v);
      if (z <= 0) continue;
      const Eigen::Vector3d p = T_target_source * source.camera.unproject(u, v, z);
      if (p.z() <= 0) continue;
      const Eigen::Vector2d px = cam.project(p);
      const int tu = int(std::lround(px.x())), tv = int(std::lround(px.y()));
      if (tu < 0 || tv < 0 || tu >= cam.width || tv >= cam.height) continue;
      const float zt = target.depth.at(tu, tv);
      if (zt <= 0) continue;
      // Depth noise grows with range (Kinect: about 1 cm at 2 m, 3 cm at 4 m), and a pixel
      // rounded across an occlusion edge sees the far side: the gate leaves both alone.
      const double gate = 0.04 + 0.02 * zt;
      ++seen;
      if (p.z() < zt - gate) ++violations;
    }
  }
  return seen == 0 ? 1.0 : double(violations) / double(seen);
}

Verification verify_pair(const std::string& target_robot, const Keyframe& target,
                         const std::string& source_robot, const Keyframe& source,
                         const LoopOptions& o, std::uint64_t seed) {
  Verification out;
  const std::vector<FeatureMatch> matches = match_features(target, source, o);
  if (matches.size() < o.min_inliers) return out;
  const std::optional<RigidFit> rigid = fit_rigid_motion(target, source, matches, o, seed);
  out.verdict = Verdict::kNoRigidMotion;
  if (!rigid) return out;
  out.verdict = Verdict::kRegistrationRejected;
  const registration::IcpResult icp = registration::refine_relative_pose(
      {target.depth, target.camera}, {source.depth, source.camera}, rigid->T_target_source, o.icp);
  const Pose correction = rigid->T_target_source.inverse() * icp.T_target_source;
  const double correction_deg = Eigen::AngleAxisd(correction.linear()).angle() * 180.0 / M_PI;
  if (icp.correspondences < 6 || icp.overlap < o.min_overlap || icp.rms > o.max_rms_m ||
      icp.conditioning < o.min_conditioning ||
      correction.translation().norm() > o.max_icp_correction_m ||
      correction_deg > o.max_icp_correction_deg) {
    return out;
  }
  const double violation =
      std::max(free_space_violation(target, source, icp.T_target_source),
               free_space_violation(source, target, icp.T_target_source.inverse()));
  if (violation > o.max_free_space_violation) return out;
  out.verdict = Verdict::kVerified;
  ClosureEvidence& e = out.evidence;
  e.closure = {target_robot, target.stamp, source_robot, source.stamp, icp.T_target_source};
  e.information = icp.information;
  e.inliers = rigid->inliers;
  e.overlap = icp.overlap;
  e.rms = icp.rms;
  return out;
}

}  // namespace mm::loops
