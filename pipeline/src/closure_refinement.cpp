#include "multimesh/pipeline/closure_refinement.h"

#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <boost/math/distributions/chi_squared.hpp>
#include <cmath>
#include <optional>
#include <tuple>
#include <utility>

#include "multimesh/data/io.h"
#include "multimesh/data/sequence.h"
#include "multimesh/data/undistortion.h"

namespace mm::pipeline {
namespace {

/// Depth frames of one robot, found by stamp.
class DepthFrames {
 public:
  explicit DepthFrames(const RobotRecording& robot)
      : robot_(&robot), list_(read_image_list(robot.sequence_dir / "depth.txt")) {}

  /// The frame at `stamp` (within kSameStampTolerance), or nothing.
  std::optional<DepthImage> at(double stamp) const {
    auto it = std::lower_bound(list_.begin(), list_.end(), stamp - kSameStampTolerance,
                               [](const ImageEntry& e, double t) { return e.timestamp < t; });
    if (it == list_.end() || it->timestamp > stamp + kSameStampTolerance) return std::nullopt;
    return read_depth_frame(*robot_, it->relative_path);
  }
  const PinholeCamera& camera() const { return robot_->camera; }

 private:
  const RobotRecording* robot_;
  std::vector<ImageEntry> list_;
};

enum class Outcome {
  kRefined,
  kMissingFrame,
  kLowOverlap,
  kIllConditioned,
  kNotConverged,
  kMovedTooFar
};

struct Refinement {
  Outcome outcome = Outcome::kMissingFrame;
  Pose T_ci_cj = Pose::Identity();
  Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Zero();  ///< posterior
  double translation_change = 0;
  double rotation_change_deg = 0;
  double change_chi2 = 0;
};

/// Per-axis sigmas of an information's translation and rotation blocks: the square roots of the
/// mean variance of each (the isotropic fit the pose graph's cost makes of them too).
std::pair<double, double> isotropic_sigmas(const Eigen::Matrix<double, 6, 6>& information) {
  const Eigen::Matrix<double, 6, 6> covariance = information.inverse();
  return {std::sqrt(covariance.topLeftCorner<3, 3>().trace() / 3),
          std::sqrt(covariance.bottomRightCorner<3, 3>().trace() / 3)};
}

/// The squared Mahalanobis distance of a change from the measured closure to its refinement
/// under the closure's own information (the change in the edge's tangent: translation and
/// rotation vector of measured^-1 refined): chi-square with 6 degrees of freedom, mean 6, if the
/// closure was as noisy as its information says and ICP exact.
double change_chi2(const Pose& measured, const Pose& refined,
                   const Eigen::Matrix<double, 6, 6>& information) {
  const Pose change = measured.inverse() * refined;
  const Eigen::AngleAxisd aa(change.linear());
  Eigen::Matrix<double, 6, 1> delta;
  delta << change.translation(), aa.angle() * aa.axis();
  return delta.dot(information * delta);
}

/// The closure registered with its own noise (`information`, its edge's) as the ICP's prior.
Refinement refine_one(const LoopClosure& closure, const Eigen::Matrix<double, 6, 6>& information,
                      const DepthFrames& frames_i, const DepthFrames& frames_j,
                      const ClosureRefinementConfig& config) {
  Refinement r;
  const std::optional<DepthImage> target = frames_i.at(closure.stamp_i);
  const std::optional<DepthImage> source = frames_j.at(closure.stamp_j);
  if (!target || !source) return r;
  registration::IcpOptions icp = config.icp;
  std::tie(icp.prior_translation_sigma, icp.prior_rotation_sigma) = isotropic_sigmas(information);
  const registration::IcpResult result = registration::refine_relative_pose(
      {*target, frames_i.camera()}, {*source, frames_j.camera()}, closure.T_ci_cj, icp);
  r.T_ci_cj = result.T_target_source;
  r.information = result.posterior_information;
  r.translation_change = (r.T_ci_cj.translation() - closure.T_ci_cj.translation()).norm();
  r.rotation_change_deg = rotation_angle_between(r.T_ci_cj, closure.T_ci_cj) * 180.0 / M_PI;
  r.change_chi2 = change_chi2(closure.T_ci_cj, r.T_ci_cj, information);
  if (result.overlap < config.min_overlap) {
    r.outcome = Outcome::kLowOverlap;
  } else if (result.conditioning < config.min_conditioning) {
    r.outcome = Outcome::kIllConditioned;
  } else if (!result.converged) {
    r.outcome = Outcome::kNotConverged;
  } else if (r.translation_change > config.max_translation_change ||
             r.rotation_change_deg > config.max_rotation_change_deg) {
    r.outcome = Outcome::kMovedTooFar;
  } else {
    r.outcome = Outcome::kRefined;
  }
  return r;
}

void count(ClosureRefinementStats& stats, const Refinement& r) {
  switch (r.outcome) {
    case Outcome::kRefined:
      ++stats.refined;
      stats.mean_translation_change += r.translation_change;
      stats.mean_rotation_change_deg += r.rotation_change_deg;
      stats.mean_change_chi2 += r.change_chi2;
      break;
    case Outcome::kMissingFrame:
      ++stats.missing_frame;
      break;
    case Outcome::kLowOverlap:
      ++stats.low_overlap;
      break;
    case Outcome::kIllConditioned:
      ++stats.ill_conditioned;
      break;
    case Outcome::kNotConverged:
      ++stats.not_converged;
      break;
    case Outcome::kMovedTooFar:
      ++stats.moved_too_far;
      break;
  }
  if (r.outcome != Outcome::kMissingFrame) ++stats.attempted;
}

/// The `confidence` quantile of the mean of n chi-square variables with 6 degrees of freedom:
/// their sum is chi-square with 6n.
double mean_chi2_bound(std::size_t n, double confidence) {
  const boost::math::chi_squared_distribution<double> sum(6.0 * double(n));
  return boost::math::quantile(sum, confidence) / double(n);
}

/// Counts and mean changes over the closures registered so far.
ClosureRefinementStats summarise(const std::vector<std::optional<Refinement>>& results,
                                 double confidence) {
  ClosureRefinementStats stats;
  for (const std::optional<Refinement>& r : results)
    if (r) count(stats, *r);
  if (stats.refined > 0) {
    stats.mean_translation_change /= double(stats.refined);
    stats.mean_rotation_change_deg /= double(stats.refined);
    stats.mean_change_chi2 /= double(stats.refined);
    stats.max_mean_change_chi2 = mean_chi2_bound(stats.refined, confidence);
  }
  return stats;
}

/// Indices 0..n-1 as `size` evenly spread ones (all of them if n <= size) and the others.
std::pair<std::vector<std::size_t>, std::vector<std::size_t>> split_sample(std::size_t n,
                                                                           std::size_t size) {
  std::vector<bool> picked(n, n <= size);
  for (std::size_t i = 0; i < size && n > size; ++i) picked[i * n / size] = true;
  std::pair<std::vector<std::size_t>, std::vector<std::size_t>> out;
  for (std::size_t k = 0; k < n; ++k) (picked[k] ? out.first : out.second).push_back(k);
  return out;
}

}  // namespace

ClosureRefinementStats refine_loop_closures(PoseGraph& graph, const BuiltPoseGraph& built,
                                            const std::vector<NumberedClosure>& closures,
                                            const std::vector<bool>& inlier,
                                            const std::vector<RobotRecording>& robots,
                                            const ClosureRefinementConfig& config) {
  std::map<std::string, DepthFrames> frames;
  for (const RobotRecording& robot : robots) frames.emplace(robot.id, DepthFrames(robot));
  std::vector<std::size_t> todo;  // indices into built.edge_of_closure
  for (std::size_t c = 0; c < built.edge_of_closure.size(); ++c) {
    if (inlier.at(built.edge_of_closure[c])) todo.push_back(c);
  }
  std::vector<std::optional<Refinement>> results(todo.size());
  const auto register_picks = [&](const std::vector<std::size_t>& picks) {
    tbb::parallel_for(std::size_t(0), picks.size(), [&](std::size_t p) {
      const std::size_t k = picks[p];
      const LoopClosure& closure = closures.at(built.closure_of_edge[todo[k]]).closure;
      const Eigen::Matrix<double, 6, 6>& information =
          graph.edges.at(built.edge_of_closure[todo[k]]).information;
      results[k] = refine_one(closure, information, frames.at(closure.robot_i),
                              frames.at(closure.robot_j), config);
    });
  };
  // A sample spread over the closures first: if its registrations already disagree with the
  // closures' noise beyond the bound for a sample of its size, the rest would not change the
  // verdict (on the 7-Scenes split this saves 20 s of registrations).
  const auto [sample, rest] = split_sample(todo.size(), config.sample_size);
  register_picks(sample);
  ClosureRefinementStats stats = summarise(results, config.mean_change_confidence);
  if (stats.refined > 0 && stats.mean_change_chi2 > stats.max_mean_change_chi2) return stats;
  register_picks(rest);
  stats = summarise(results, config.mean_change_confidence);
  // ICP moving the closures by more than their noise on average is a systematic disagreement
  // between the depth and the poses (as on 7-Scenes), or the closures' noise is understated.
  // Either way mixing the two would bend the graph.
  if (stats.refined == 0 || stats.mean_change_chi2 > stats.max_mean_change_chi2) return stats;
  stats.applied = true;
  // The refinement replaces the measurement: its information is what the closure and the pairs
  // knew together (the ICP's posterior).
  for (std::size_t k = 0; k < todo.size(); ++k) {
    if (results[k]->outcome != Outcome::kRefined) continue;
    PoseGraphEdge& edge = graph.edges.at(built.edge_of_closure[todo[k]]);
    edge.measurement = results[k]->T_ci_cj;
    edge.information = results[k]->information;
  }
  return stats;
}

pgo::PgoResult resolve_with_inliers(const PoseGraph& graph, const pgo::PgoResult& previous,
                                    const pgo::PgoOptions& options) {
  PoseGraph inliers;
  inliers.vertices = previous.graph.vertices;
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    if (previous.inlier.at(e)) inliers.edges.push_back(graph.edges[e]);
  }
  pgo::PgoOptions least_squares = options;
  least_squares.robust = pgo::Robust::kNone;
  least_squares.init = pgo::Init::kVertices;
  least_squares.initialization_weights.clear();
  const pgo::PgoResult solved = pgo::optimize_pose_graph(inliers, least_squares);
  pgo::PgoResult result = previous;
  result.graph = graph;
  result.graph.vertices = solved.graph.vertices;
  result.cost = solved.cost;
  result.iterations += solved.iterations;
  result.newton_iterations += solved.newton_iterations;
  result.seconds += solved.seconds;
  result.converged = solved.converged;
  return result;
}

}  // namespace mm::pipeline
