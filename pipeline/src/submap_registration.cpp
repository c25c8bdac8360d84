#include "multimesh/pipeline/submap_registration.h"

#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <optional>
#include <set>
#include <unordered_map>

#include "multimesh/data/io.h"
#include "multimesh/data/sequence.h"
#include "multimesh/data/undistortion.h"
#include "multimesh/registration/icp.h"

namespace mm::pipeline {
namespace {

/// At most this many of a keyframe's visible points take part in the view-overlap test: enough
/// for a share to a few per cent, and the test stays a small part of a registration's cost.
constexpr std::size_t kViewSamples = 400;

/// A sub-map's mesh thinned to one point per cell: the mean of the cell's vertices with their mean
/// normal (cells whose normals cancel, the two faces of a thin wall, are dropped).
struct SurfacePoints {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector3d> normals;
  std::size_t size() const { return points.size(); }
};

struct CellKey {
  long x, y, z;
  bool operator==(const CellKey& o) const { return x == o.x && y == o.y && z == o.z; }
};
struct CellHash {
  std::size_t operator()(const CellKey& k) const {
    return std::size_t(k.x) * 73856093u ^ std::size_t(k.y) * 19349663u ^
           std::size_t(k.z) * 83492791u;
  }
};

/// Deterministic: cells in the order of their first vertex.
SurfacePoints thin_surface(const TriangleMesh& mesh, double cell) {
  struct Sum {
    Eigen::Vector3d point = Eigen::Vector3d::Zero();
    Eigen::Vector3d normal = Eigen::Vector3d::Zero();
    int count = 0;
  };
  std::unordered_map<CellKey, std::size_t, CellHash> index;
  std::vector<Sum> sums;
  for (std::size_t v = 0; v < mesh.vertices.size() && mesh.has_normals(); ++v) {
    const Eigen::Vector3d p = mesh.vertices[v].cast<double>();
    const CellKey key{long(std::floor(p.x() / cell)), long(std::floor(p.y() / cell)),
                      long(std::floor(p.z() / cell))};
    const auto [it, inserted] = index.emplace(key, sums.size());
    if (inserted) sums.emplace_back();
    Sum& sum = sums[it->second];
    sum.point += p;
    sum.normal += mesh.normals[v].cast<double>();
    ++sum.count;
  }
  SurfacePoints out;
  for (const Sum& sum : sums) {
    if (sum.normal.norm() < 0.5 * sum.count) continue;
    out.points.push_back(sum.point / sum.count);
    out.normals.push_back(sum.normal.normalized());
  }
  return out;
}

/// A keyframe of a sub-map, at the solved poses, with what it sees of its own sub-map.
struct KeyframeView {
  std::size_t robot = 0;
  std::size_t submap = 0;
  const GraphNode* node = nullptr;
  Pose T_world_camera = Pose::Identity();  ///< solved
  std::vector<Eigen::Vector3d> seen;       ///< world points of its sub-map in its view
  Eigen::AlignedBox3d box;                 ///< of `seen`
};

/// Whether a world point lies in the camera's image and depth range.
bool in_view(const PinholeCamera& camera, const Pose& T_camera_world, const Eigen::Vector3d& p,
             double min_depth, double max_depth) {
  const Eigen::Vector3d c = T_camera_world * p;
  if (c.z() < min_depth || c.z() > max_depth) return false;
  const Eigen::Vector2d px = camera.project(c);
  return camera.contains(px.x(), px.y());
}

/// The keyframe's view of its sub-map's surface (odometry frame), moved by the keyframe's own
/// correction X_world X_odom^-1: the points in its image and depth range whose normal faces it.
KeyframeView keyframe_view(std::size_t r, std::size_t k, const GraphNode& node,
                           const SurfacePoints& surface, const Pose& T_world_camera,
                           const PinholeCamera& camera, const registration::IcpOptions& icp) {
  KeyframeView view{r, k, &node, T_world_camera, {}, {}};
  const Pose T_camera_odom = node.T_odom_camera.inverse();
  const Pose correction = T_world_camera * T_camera_odom;
  std::vector<Eigen::Vector3d> seen;
  for (std::size_t i = 0; i < surface.size(); ++i) {
    const Eigen::Vector3d c = T_camera_odom * surface.points[i];
    if ((T_camera_odom.linear() * surface.normals[i]).dot(c) >= 0) continue;  // seen from behind
    if (!in_view(camera, Pose::Identity(), c, icp.min_depth, icp.max_depth)) continue;
    seen.push_back(correction * surface.points[i]);
  }
  const std::size_t n = std::min(seen.size(), kViewSamples);
  for (std::size_t i = 0; i < n; ++i) {
    view.seen.push_back(seen[i * seen.size() / n]);
    view.box.extend(view.seen.back());
  }
  return view;
}

/// The share of a's view that b sees (image and depth range; occlusion is ICP's to find).
double share_seen(const KeyframeView& a, const KeyframeView& b, const PinholeCamera& camera_b,
                  const registration::IcpOptions& icp) {
  if (a.seen.empty()) return 0;
  const Pose T_b_world = b.T_world_camera.inverse();
  std::size_t inside = 0;
  for (const Eigen::Vector3d& p : a.seen) {
    inside += in_view(camera_b, T_b_world, p, icp.min_depth, icp.max_depth) ? 1 : 0;
  }
  return double(inside) / double(a.seen.size());
}

/// Every keyframe node of every sub-map, with its view.
std::vector<KeyframeView> keyframe_views(const std::vector<RobotFusedMap>& robots,
                                         const BuiltPoseGraph& built, const PoseGraph& solved,
                                         const SubmapRegistrationConfig& config, double cell,
                                         std::size_t& submaps) {
  struct Work {
    std::size_t robot, submap;
    std::vector<const GraphNode*> keyframes;
  };
  std::vector<Work> work;
  for (std::size_t r = 0; r < robots.size(); ++r) {
    const auto nodes = built.nodes.find(robots[r].recording->id);
    if (nodes == built.nodes.end()) continue;
    for (std::size_t k = 0; k < robots[r].map->submaps.size(); ++k) {
      const Submap& s = robots[r].map->submaps[k];
      Work w{r, k, {}};
      for (const GraphNode& n : nodes->second) {
        if (n.keyframe && n.stamp >= s.first_stamp && n.stamp <= s.last_stamp) {
          w.keyframes.push_back(&n);
        }
      }
      if (!w.keyframes.empty() && s.end_vertex > s.first_vertex) work.push_back(std::move(w));
    }
  }
  submaps = work.size();
  std::vector<std::vector<KeyframeView>> views(work.size());
  tbb::parallel_for(std::size_t(0), work.size(), [&](std::size_t w) {
    const RobotFusedMap& robot = robots[work[w].robot];
    const SurfacePoints surface = thin_surface(submap_mesh(*robot.map, work[w].submap), cell);
    for (const GraphNode* node : work[w].keyframes) {
      views[w].push_back(keyframe_view(work[w].robot, work[w].submap, *node, surface,
                                       solved.vertices.at(node->key), robot.recording->camera,
                                       config.icp));
    }
  });
  std::vector<KeyframeView> all;
  for (std::vector<KeyframeView>& v : views) {
    for (KeyframeView& kv : v) all.push_back(std::move(kv));
  }
  return all;
}

/// Whether two sub-maps are compared: of one group, and not the same or consecutive sub-maps of
/// one robot (the odometry joins those, and they are one camera's continuous view).
bool compared(const RobotFusedMap& ra, std::size_t ka, const RobotFusedMap& rb, std::size_t kb,
              bool same_robot) {
  if (same_robot) return ka + 1 < kb || kb + 1 < ka;
  return ra.group >= 0 && ra.group == rb.group;
}

struct KeyframePair {
  std::size_t a = 0, b = 0;  ///< indices into the views: target a, source b
  double view_overlap = 0;
};

/// The smaller of the shares of each view that the other sees.
double view_overlap(const KeyframeView& a, const KeyframeView& b,
                    const std::vector<RobotFusedMap>& robots, const registration::IcpOptions& icp) {
  return std::min(share_seen(a, b, robots[b.robot].recording->camera, icp),
                  share_seen(b, a, robots[a.robot].recording->camera, icp));
}

/// Pairs of keyframes of compared sub-maps whose boxes meet, with their view overlap.
std::vector<KeyframePair> overlapping_views(const std::vector<KeyframeView>& views,
                                            const std::vector<RobotFusedMap>& robots,
                                            const SubmapRegistrationConfig& config) {
  std::vector<KeyframePair> boxed;
  for (std::size_t a = 0; a < views.size(); ++a) {
    for (std::size_t b = a + 1; b < views.size(); ++b) {
      const KeyframeView &va = views[a], &vb = views[b];
      if (compared(robots[va.robot], va.submap, robots[vb.robot], vb.submap,
                   va.robot == vb.robot) &&
          va.box.intersects(vb.box)) {
        boxed.push_back({a, b, 0});
      }
    }
  }
  tbb::parallel_for(std::size_t(0), boxed.size(), [&](std::size_t p) {
    boxed[p].view_overlap = view_overlap(views[boxed[p].a], views[boxed[p].b], robots, config.icp);
  });
  return boxed;
}

/// Of `candidates`, for each keyframe the pairs_per_keyframe whose views overlap its own most
/// (at least min_view_overlap); a pair either end chose, once, in candidate order.
std::vector<KeyframePair> best_per_keyframe(const std::vector<KeyframePair>& candidates,
                                            std::size_t keyframes,
                                            const SubmapRegistrationConfig& config) {
  std::vector<std::vector<std::size_t>> of_keyframe(keyframes);
  for (std::size_t p = 0; p < candidates.size(); ++p) {
    if (candidates[p].view_overlap < config.min_view_overlap) continue;
    of_keyframe[candidates[p].a].push_back(p);
    of_keyframe[candidates[p].b].push_back(p);
  }
  std::vector<char> chosen(candidates.size(), 0);
  for (std::vector<std::size_t>& mine : of_keyframe) {
    // Largest overlap first; ties by candidate index, so the choice does not depend on the sort.
    std::sort(mine.begin(), mine.end(), [&](std::size_t x, std::size_t y) {
      return candidates[x].view_overlap != candidates[y].view_overlap
                 ? candidates[x].view_overlap > candidates[y].view_overlap
                 : x < y;
    });
    const std::size_t n = std::min(mine.size(), config.pairs_per_keyframe);
    for (std::size_t i = 0; i < n; ++i) chosen[mine[i]] = 1;
  }
  std::vector<KeyframePair> pairs;
  for (std::size_t p = 0; p < candidates.size(); ++p) {
    if (chosen[p]) pairs.push_back(candidates[p]);
  }
  return pairs;
}

/// Each keyframe with the robot's next one, where their views overlap: registered one to the
/// next, a robot's keyframes form a chain that joins the clusters of views the other pairs tie
/// together. Without it those clusters were placed against each other by the odometry and the
/// closures alone (on a 3-robot synthetic room, three clusters of 43, 24 and 17 keyframes, each
/// within 0.3 mm of the truth inside, 5-6 mm off as a whole).
std::vector<KeyframePair> chain_pairs(const std::vector<KeyframeView>& views,
                                      const std::vector<RobotFusedMap>& robots,
                                      const SubmapRegistrationConfig& config) {
  std::vector<KeyframePair> pairs;
  for (std::size_t a = 0; a + 1 < views.size(); ++a) {
    if (views[a].robot != views[a + 1].robot) continue;
    const double overlap = view_overlap(views[a], views[a + 1], robots, config.icp);
    if (overlap >= config.min_view_overlap) pairs.push_back({a, a + 1, overlap});
  }
  return pairs;
}

/// The pairs to register: each keyframe's best-overlapping keyframes of other sub-maps, and the
/// chain of each robot's keyframes. `submap_pairs` gets how many pairs of sub-maps they join.
std::vector<KeyframePair> chosen_pairs(const std::vector<KeyframeView>& views,
                                       const std::vector<RobotFusedMap>& robots,
                                       const SubmapRegistrationConfig& config,
                                       std::size_t& submap_pairs) {
  std::vector<KeyframePair> pairs =
      best_per_keyframe(overlapping_views(views, robots, config), views.size(), config);
  for (const KeyframePair& p : chain_pairs(views, robots, config)) pairs.push_back(p);
  std::set<std::pair<std::pair<std::size_t, std::size_t>, std::pair<std::size_t, std::size_t>>>
      joined;
  for (const KeyframePair& p : pairs) {
    const KeyframeView &va = views[p.a], &vb = views[p.b];
    if (va.robot != vb.robot || va.submap != vb.submap) {
      joined.insert({{va.robot, va.submap}, {vb.robot, vb.submap}});
    }
  }
  submap_pairs = joined.size();
  return pairs;
}

/// The keyframes' depth frames that the pairs name, read once each and reduced for registration.
std::vector<std::optional<registration::DepthFrame>> depth_frames(
    const std::vector<KeyframeView>& views, const std::vector<KeyframePair>& pairs,
    const std::vector<RobotFusedMap>& robots, const registration::IcpOptions& icp) {
  std::vector<char> needed(views.size(), 0);
  for (const KeyframePair& p : pairs) needed[p.a] = needed[p.b] = 1;
  std::vector<std::vector<ImageEntry>> lists;
  for (const RobotFusedMap& r : robots) {
    lists.push_back(read_image_list(r.recording->sequence_dir / "depth.txt"));
  }
  std::vector<std::optional<registration::DepthFrame>> frames(views.size());
  tbb::parallel_for(std::size_t(0), views.size(), [&](std::size_t v) {
    if (!needed[v]) return;
    const RobotRecording& recording = *robots[views[v].robot].recording;
    const std::vector<ImageEntry>& list = lists[views[v].robot];
    const double stamp = views[v].node->stamp;
    const auto it = std::lower_bound(list.begin(), list.end(), stamp - kSameStampTolerance,
                                     [](const ImageEntry& e, double t) { return e.timestamp < t; });
    if (it == list.end() || it->timestamp > stamp + kSameStampTolerance) return;
    frames[v] = registration::reduced_for_registration(
        read_depth_frame(recording, it->relative_path), recording.camera, icp);
  });
  return frames;
}

enum class PairOutcome {
  kRegistered,
  kLowOverlap,
  kIllConditioned,
  kNotConverged,
  kMovedTooFar,
  kContradicted
};

struct PairResult {
  PairOutcome outcome = PairOutcome::kLowOverlap;
  SubmapConstraint constraint;
};

PairResult register_pair(const KeyframeView& target, const registration::DepthFrame& target_frame,
                         const KeyframeView& source, const registration::DepthFrame& source_frame,
                         double view_overlap, const SubmapRegistrationConfig& config) {
  const Pose start = target.T_world_camera.inverse() * source.T_world_camera;
  const registration::IcpResult result = registration::refine_relative_pose(
      {target_frame.depth, target_frame.camera}, {source_frame.depth, source_frame.camera}, start,
      config.icp);
  PairResult r;
  SubmapConstraint& c = r.constraint;
  c.edge.from = target.node->key;
  c.edge.to = source.node->key;
  c.edge.measurement = result.T_target_source;
  // What the pairs measured, not the posterior: the prior is the graph's own solution, which the
  // graph must not be told a second time.
  c.edge.information = result.information;
  c.edge.kind = EdgeKind::kLoopClosure;
  c.target_robot = target.robot;
  c.target_submap = target.submap;
  c.source_robot = source.robot;
  c.source_submap = source.submap;
  c.view_overlap = view_overlap;
  c.overlap = result.overlap;
  c.rms = result.rms;
  c.conditioning = result.conditioning;
  c.free_space_violation = result.free_space_violation;
  c.translation_change = (result.T_target_source.translation() - start.translation()).norm();
  c.rotation_change_deg = rotation_angle_between(result.T_target_source, start) * 180.0 / M_PI;
  if (result.overlap < config.min_overlap) {
    r.outcome = PairOutcome::kLowOverlap;
  } else if (result.conditioning < config.min_conditioning) {
    r.outcome = PairOutcome::kIllConditioned;
  } else if (!result.converged) {
    r.outcome = PairOutcome::kNotConverged;
  } else if (c.translation_change > config.max_translation_change ||
             c.rotation_change_deg > config.max_rotation_change_deg) {
    r.outcome = PairOutcome::kMovedTooFar;
  } else if (result.free_space_violation > config.max_free_space_violation) {
    r.outcome = PairOutcome::kContradicted;
  } else {
    r.outcome = PairOutcome::kRegistered;
  }
  return r;
}

void count(const PairResult& r, SubmapRegistrationStats& stats) {
  switch (r.outcome) {
    case PairOutcome::kRegistered:
      ++stats.registered;
      stats.same_robot += r.constraint.source_robot == r.constraint.target_robot ? 1 : 0;
      stats.mean_translation_change += r.constraint.translation_change;
      stats.mean_rotation_change_deg += r.constraint.rotation_change_deg;
      break;
    case PairOutcome::kLowOverlap:
      ++stats.low_overlap;
      break;
    case PairOutcome::kIllConditioned:
      ++stats.ill_conditioned;
      break;
    case PairOutcome::kNotConverged:
      ++stats.not_converged;
      break;
    case PairOutcome::kMovedTooFar:
      ++stats.moved_too_far;
      break;
    case PairOutcome::kContradicted:
      ++stats.contradicted;
      break;
  }
}

}  // namespace

std::vector<SubmapConstraint> register_overlapping_submaps(
    const std::vector<RobotFusedMap>& robots, const BuiltPoseGraph& built, const PoseGraph& solved,
    const SubmapRegistrationConfig& config, double voxel_size, SubmapRegistrationStats& stats) {
  stats = {};
  const double cell = config.cell > 0 ? config.cell : 2.0 * voxel_size;
  const std::vector<KeyframeView> views =
      keyframe_views(robots, built, solved, config, cell, stats.submaps);
  const std::vector<KeyframePair> pairs = chosen_pairs(views, robots, config, stats.submap_pairs);
  stats.candidate_pairs = pairs.size();
  const auto frames = depth_frames(views, pairs, robots, config.icp);
  std::vector<std::optional<PairResult>> results(pairs.size());
  tbb::parallel_for(std::size_t(0), pairs.size(), [&](std::size_t p) {
    const KeyframePair& pair = pairs[p];
    if (!frames[pair.a] || !frames[pair.b]) return;  // a keyframe stamp with no depth frame
    results[p] = register_pair(views[pair.a], *frames[pair.a], views[pair.b], *frames[pair.b],
                               pair.view_overlap, config);
  });
  std::vector<SubmapConstraint> constraints;
  std::vector<double> rms;
  for (const std::optional<PairResult>& r : results) {
    if (!r) continue;
    count(*r, stats);
    if (r->outcome != PairOutcome::kRegistered) continue;
    constraints.push_back(r->constraint);
    rms.push_back(r->constraint.rms);
  }
  if (!constraints.empty()) {
    stats.mean_translation_change /= double(constraints.size());
    stats.mean_rotation_change_deg /= double(constraints.size());
    std::nth_element(rms.begin(), rms.begin() + rms.size() / 2, rms.end());
    stats.median_rms = rms[rms.size() / 2];
  }
  return constraints;
}

}  // namespace mm::pipeline
