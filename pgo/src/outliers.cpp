#include "multimesh/pgo/outliers.h"

#include <Eigen/Geometry>
#include <cmath>
#include <random>

namespace mm::pgo {
namespace {

// Uniform in [0, 1) from the 32-bit engine by our own formula, so the draws are the same with any
// standard library.
double uniform(std::mt19937& rng) { return rng() / 4294967296.0; }

// A uniformly random rotation: a unit quaternion from Shoemake's method.
Eigen::Matrix3d random_rotation(std::mt19937& rng) {
  const double u1 = uniform(rng), u2 = uniform(rng), u3 = uniform(rng);
  const Eigen::Quaterniond q(
      std::sqrt(u1) * std::cos(2 * M_PI * u3), std::sqrt(1 - u1) * std::sin(2 * M_PI * u2),
      std::sqrt(1 - u1) * std::cos(2 * M_PI * u2), std::sqrt(u1) * std::sin(2 * M_PI * u3));
  return q.normalized().toRotationMatrix();
}

}  // namespace

PoseGraph add_random_outliers(const PoseGraph& graph, const OutlierOptions& options,
                              std::vector<bool>* is_outlier) {
  PoseGraph out = graph;
  std::vector<Key> keys;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(INFINITY), hi = -lo;
  for (const auto& [key, pose] : graph.vertices) {
    keys.push_back(key);
    lo = lo.cwiseMin(pose.translation());
    hi = hi.cwiseMax(pose.translation());
  }
  std::vector<std::size_t> loops;
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    const bool counted = options.inter_robot_only ? graph.edges[e].is_inter_robot()
                                                  : graph.edges[e].kind == EdgeKind::kLoopClosure;
    if (counted) loops.push_back(e);
  }
  if (is_outlier != nullptr) is_outlier->assign(graph.edges.size(), false);
  if (keys.size() < 3 || !(options.fraction > 0) || options.fraction >= 1) return out;
  const double half_side = keys.empty() ? 1.0 : std::max((hi - lo).norm() / 4, 1e-3);
  const auto count = static_cast<std::size_t>(
      std::llround(options.fraction / (1 - options.fraction) * static_cast<double>(loops.size())));
  std::mt19937 rng(options.seed);
  std::size_t added = 0;
  for (std::size_t attempt = 0; added < count && attempt < 100 * count + 100; ++attempt) {
    const Key a = keys[rng() % keys.size()];
    const Key b = keys[rng() % keys.size()];
    if (a == b || classify_edge(a, b) == EdgeKind::kOdometry ||
        classify_edge(b, a) == EdgeKind::kOdometry) {
      continue;
    }
    if (options.inter_robot_only && key_robot(a) == key_robot(b)) continue;
    PoseGraphEdge edge;
    edge.from = a;
    edge.to = b;
    edge.kind = EdgeKind::kLoopClosure;
    edge.measurement.linear() = random_rotation(rng);
    edge.measurement.translation() =
        Eigen::Vector3d(2 * uniform(rng) - 1, 2 * uniform(rng) - 1, 2 * uniform(rng) - 1) *
        half_side;
    edge.information = loops.empty() ? Eigen::Matrix<double, 6, 6>::Identity()
                                     : graph.edges[loops[rng() % loops.size()]].information;
    out.edges.push_back(edge);
    if (is_outlier != nullptr) is_outlier->push_back(true);
    ++added;
  }
  return out;
}

}  // namespace mm::pgo
