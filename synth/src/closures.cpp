#include "multimesh/synth/closures.h"

#include <algorithm>
#include <cmath>
#include <map>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/synth/drift.h"
#include "multimesh/synth/random.h"

namespace mm::synth {

ViewSample make_view_sample(std::string robot_id, std::size_t frame, double stamp,
                            const Pose& T_world_camera, const PinholeCamera& camera,
                            const DepthImage& depth, int stride) {
  ViewSample s;
  s.robot_id = std::move(robot_id);
  s.frame = frame;
  s.stamp = stamp;
  s.T_world_camera = T_world_camera;
  s.camera = camera.every_kth_pixel(stride);  // pixel u of the small image is u * stride
  s.depth = DepthImage(s.camera.width, s.camera.height, 0.0f);
  for (int v = 0; v < s.camera.height; ++v) {
    for (int u = 0; u < s.camera.width; ++u) {
      const float z = depth.at(u * stride, v * stride);
      if (!(z > 0) || !std::isfinite(z)) continue;
      s.depth.at(u, v) = z;
      s.points_world.push_back(T_world_camera * camera.unproject(u * stride, v * stride, z));
    }
  }
  return s;
}

double view_overlap(const ViewSample& a, const ViewSample& b) {
  if (a.points_world.empty()) return 0.0;
  const Pose T_b_world = b.T_world_camera.inverse();
  std::size_t seen = 0;
  for (const Eigen::Vector3d& p : a.points_world) {
    const Eigen::Vector3d q = T_b_world * p;
    if (q.z() <= 0.05) continue;
    const Eigen::Vector2d uv = b.camera.project(q);
    const int u = int(std::lround(uv.x())), v = int(std::lround(uv.y()));
    if (u < 0 || v < 0 || u >= b.camera.width || v >= b.camera.height) continue;
    const float z = b.depth.at(u, v);
    // Same surface: depth agrees within sensor noise and the pixel footprint of a slanted surface.
    if (z > 0 && std::abs(q.z() - z) < 0.03 + 0.02 * q.z()) ++seen;
  }
  return double(seen) / double(a.points_world.size());
}

namespace {

double angle_between_views(const Pose& a, const Pose& b) {
  return std::acos(std::clamp(a.linear().col(2).dot(b.linear().col(2)), -1.0, 1.0));
}

Pose perturb(const Pose& T, Rng& rng, double sigma_t, double sigma_r) {
  Eigen::Vector3d omega, dt;
  for (int i = 0; i < 3; ++i) omega[i] = rng.normal(sigma_r);
  for (int i = 0; i < 3; ++i) dt[i] = rng.normal(sigma_t);
  Pose out = T;
  out.linear() = T.linear() * exp_so3(omega);
  out.translation() += dt;
  return out;
}

struct Candidate {
  std::size_t a, b;
  double overlap;
};

bool too_close(const std::vector<Candidate>& taken, const std::vector<ViewSample>& views,
               const Candidate& c, std::size_t spacing) {
  for (const Candidate& t : taken) {
    const auto gap = [](std::size_t x, std::size_t y) { return x > y ? x - y : y - x; };
    if (gap(views[t.a].frame, views[c.a].frame) < spacing &&
        gap(views[t.b].frame, views[c.b].frame) < spacing) {
      return true;
    }
  }
  return false;
}

}  // namespace

std::vector<TruthClosure> make_loop_closures(const std::vector<ViewSample>& views,
                                             const ClosureOptions& options, std::uint64_t seed) {
  if (!(options.outlier_ratio >= 0.0 && options.outlier_ratio < 1.0)) {
    throw InputError("outlier ratio must be in [0, 1), got " +
                     std::to_string(options.outlier_ratio));
  }
  const double deg = M_PI / 180.0;
  // Candidates per robot pair (ordered so robot_i <= robot_j), best overlap first.
  std::map<std::pair<std::string, std::string>, std::vector<Candidate>> candidates;
  for (std::size_t i = 0; i < views.size(); ++i) {
    for (std::size_t j = i + 1; j < views.size(); ++j) {
      std::size_t a = i, b = j;
      if (views[b].robot_id < views[a].robot_id ||
          (views[a].robot_id == views[b].robot_id && views[b].frame < views[a].frame)) {
        std::swap(a, b);
      }
      const ViewSample& va = views[a];
      const ViewSample& vb = views[b];
      if (va.robot_id == vb.robot_id && vb.frame - va.frame < options.min_frame_gap) continue;
      if (angle_between_views(va.T_world_camera, vb.T_world_camera) > options.max_angle_deg * deg) {
        continue;
      }
      const double overlap = std::min(view_overlap(va, vb), view_overlap(vb, va));
      if (overlap < options.min_overlap) continue;
      candidates[{va.robot_id, vb.robot_id}].push_back({a, b, overlap});
    }
  }
  std::vector<Candidate> chosen;
  for (auto& [pair, list] : candidates) {
    std::stable_sort(list.begin(), list.end(),
                     [](const Candidate& x, const Candidate& y) { return x.overlap > y.overlap; });
    std::vector<Candidate> taken;
    for (const Candidate& c : list) {
      if (taken.size() >= options.max_per_robot_pair) break;
      if (!too_close(taken, views, c, options.min_spacing)) taken.push_back(c);
    }
    chosen.insert(chosen.end(), taken.begin(), taken.end());
  }

  Rng rng(seed);
  std::vector<TruthClosure> out;
  for (const Candidate& c : chosen) {
    TruthClosure t;
    const ViewSample& va = views[c.a];
    const ViewSample& vb = views[c.b];
    t.T_true = va.T_world_camera.inverse() * vb.T_world_camera;
    t.measured = {
        va.robot_id, va.stamp, vb.robot_id, vb.stamp,
        perturb(t.T_true, rng, options.translation_sigma_m, options.rotation_sigma_deg * deg)};
    t.inlier = true;
    out.push_back(t);
  }
  // outliers / (inliers + outliers) = ratio.
  const std::size_t inliers = out.size();
  const auto outliers = std::size_t(
      std::lround(options.outlier_ratio / (1.0 - options.outlier_ratio) * double(inliers)));
  for (std::size_t k = 0; k < outliers && views.size() >= 2;) {
    std::size_t a = rng.index(views.size()), b = rng.index(views.size());
    if (views[b].robot_id < views[a].robot_id ||
        (views[a].robot_id == views[b].robot_id && views[b].frame < views[a].frame)) {
      std::swap(a, b);
    }
    if (a == b) continue;
    TruthClosure t;
    t.T_true = views[a].T_world_camera.inverse() * views[b].T_world_camera;
    // A wrong pose: random translation in a 4 m cube, random rotation up to 180 degrees.
    Pose wrong = Pose::Identity();
    Eigen::Vector3d axis(rng.normal(), rng.normal(), rng.normal());
    if (axis.norm() < 1e-9) continue;
    wrong.linear() = exp_so3(axis.normalized() * rng.uniform(0.0, M_PI));
    wrong.translation() =
        Eigen::Vector3d(rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-2, 2));
    const Pose error = t.T_true.inverse() * wrong;
    // Keep only poses that are clearly wrong, so "outlier" means something to a test.
    if (error.translation().norm() < 0.5 && Eigen::AngleAxisd(error.linear()).angle() < 20 * deg) {
      continue;
    }
    t.measured = {views[a].robot_id, views[a].stamp, views[b].robot_id, views[b].stamp, wrong};
    t.inlier = false;
    out.push_back(t);
    ++k;
  }
  std::stable_sort(out.begin(), out.end(), [](const TruthClosure& x, const TruthClosure& y) {
    return std::tie(x.measured.robot_i, x.measured.stamp_i, x.measured.robot_j,
                    x.measured.stamp_j) <
           std::tie(y.measured.robot_i, y.measured.stamp_i, y.measured.robot_j, y.measured.stamp_j);
  });
  return out;
}

void write_closures(const std::filesystem::path& dir, const std::vector<TruthClosure>& closures) {
  std::vector<LoopClosure> measured;
  for (const TruthClosure& c : closures) measured.push_back(c.measured);
  std::vector<ClosureTruth> truth;
  for (const TruthClosure& c : closures) {
    ClosureTruth record{c.measured, c.inlier};
    record.truth.T_ci_cj = c.T_true;
    truth.push_back(record);
  }
  write_loop_closures(dir / "loop_closures.txt", measured);
  write_closure_truth(dir / "loop_closures_truth.txt", truth);
}

}  // namespace mm::synth
