#include "multimesh/pipeline/odometry_noise.h"

#include <Eigen/Cholesky>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <boost/math/distributions/chi_squared.hpp>
#include <cstdint>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <utility>

#include "multimesh/pipeline/closure_noise.h"

namespace mm::pipeline {
namespace {

/// Fewer pairs than this measure no scale (as for the closures' noise).
constexpr std::size_t kMinPairs = 6;

using Matrix6 = Eigen::Matrix<double, 6, 6>;
using Vector6 = Eigen::Matrix<double, 6, 1>;

/// The adjoint of T on tangent vectors (translation, rotation vector) perturbing on the right:
/// T exp(delta) = exp(Ad(T) delta) T.
Matrix6 adjoint(const Pose& T) {
  const Eigen::Matrix3d R = T.linear();
  const Eigen::Vector3d t = T.translation();
  Eigen::Matrix3d t_hat;
  t_hat << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  Matrix6 ad = Matrix6::Zero();
  ad.topLeftCorner<3, 3>() = R;
  ad.topRightCorner<3, 3>() = t_hat * R;
  ad.bottomRightCorner<3, 3>() = R;
  return ad;
}

/// The odometry from node `first` to node `last` of one robot (first < last) and its covariance
/// under the edges' assumed noise, or nothing where an edge is missing (a segment starts). The
/// chain Z_1 exp(d_1) ... Z_n exp(d_n) is Z exp(sum_k Ad(X_k^-1) d_k) to first order, X_k the
/// product of the edges after k, so the covariance is sum_k Ad(X_k^-1) Sigma_k Ad(X_k^-1)^T.
struct Chain {
  Pose relative = Pose::Identity();
  Matrix6 covariance = Matrix6::Zero();
};
std::optional<Chain> odometry_chain(
    const std::map<std::pair<Key, Key>, const PoseGraphEdge*>& odometry_edge, Key first, Key last) {
  const char robot = key_robot(first);
  Chain chain;
  // Built from the last edge backwards, so that `relative` is X_k when edge k is added.
  for (std::uint64_t k = key_index(last); k > key_index(first); --k) {
    const auto it = odometry_edge.find({make_key(robot, k - 1), make_key(robot, k)});
    if (it == odometry_edge.end()) return std::nullopt;
    const Matrix6 ad = adjoint(chain.relative.inverse());
    chain.covariance += ad * it->second->information.inverse() * ad.transpose();
    chain.relative = it->second->measurement * chain.relative;
  }
  return chain;
}

/// The difference Z_odometry^-1 Z_registration between the two measurements of one keyframe
/// pair, in the tangent, whitened by the odometry's assumed covariance: unit variance per
/// component if the odometry is as noisy as assumed and the registration exact. As two 3-vectors,
/// for clipped_sigma.
std::pair<Eigen::Vector3d, Eigen::Vector3d> whitened_difference(const Chain& odometry,
                                                                const Pose& registered) {
  const Pose difference = odometry.relative.inverse() * registered;
  const Eigen::AngleAxisd aa(difference.linear());
  Vector6 d;
  d << difference.translation(), aa.angle() * aa.axis();
  const Vector6 w = odometry.covariance.llt().matrixL().solve(d);
  return {w.head<3>(), w.tail<3>()};
}

/// Whitened differences, as translation-part and rotation-part 3-vectors.
struct Differences {
  std::vector<Eigen::Vector3d> first, second;
};

/// One scale for the whole covariance: after whitening, the translation and rotation parts mix,
/// and every component has the same unit variance under the assumed noise.
double scale_of(const Differences& d) {
  std::vector<Eigen::Vector3d> components = d.first;
  components.insert(components.end(), d.second.begin(), d.second.end());
  return clipped_sigma(components);
}

/// A keyframe pair measured twice: by the odometry's chain and by a registration.
struct MeasuredPair {
  Chain odometry;
  Pose registered;
  Key first = 0, last = 0;  ///< the chain's nodes, first < last
};

/// The length scale L that best maps the odometry's translations onto the registrations': a
/// chain's translation is linear in its edges' translations (sum of R_k t_k, the rotations
/// unchanged), so scaling every edge by L scales it by L, and L = sum t_reg . t_odo / sum
/// |t_odo|^2 in least squares. Pairs whose misfit is beyond 3 times the median misfit (a
/// registration slid along a wall) are left out of a second fit. 1 without pairs that moved.
double length_scale(const std::vector<const MeasuredPair*>& pairs) {
  const auto fit = [&](double misfit_bound) {
    double num = 0, den = 0;
    for (const MeasuredPair* p : pairs) {
      const Eigen::Vector3d t_odo = p->odometry.relative.translation();
      const Eigen::Vector3d t_reg = p->registered.translation();
      if ((t_reg - t_odo).norm() > misfit_bound) continue;
      num += t_reg.dot(t_odo);
      den += t_odo.squaredNorm();
    }
    return den > 0 ? num / den : 1.0;
  };
  const double first = fit(std::numeric_limits<double>::infinity());
  std::vector<double> misfits;
  for (const MeasuredPair* p : pairs) {
    misfits.push_back(
        (p->registered.translation() - first * p->odometry.relative.translation()).norm());
  }
  if (misfits.empty()) return 1.0;
  std::nth_element(misfits.begin(), misfits.begin() + misfits.size() / 2, misfits.end());
  return fit(3.0 * misfits[misfits.size() / 2]);
}

/// The whitened differences of `pairs` with the odometry's translations scaled by `length`.
Differences differences(const std::vector<const MeasuredPair*>& pairs, double length) {
  Differences d;
  for (const MeasuredPair* p : pairs) {
    Chain scaled = p->odometry;
    scaled.relative.translation() *= length;
    const auto [t, r] = whitened_difference(scaled, p->registered);
    d.first.push_back(t);
    d.second.push_back(r);
  }
  return d;
}

/// The odometry edges of `pairs` whose chain agrees with its registration at the scale's noise:
/// the whitened difference's chi-square, at the length and noise scales found, within the 0.99
/// quantile of chi-square with 6 degrees of freedom. Each edge of an agreeing chain is confirmed.
std::vector<std::pair<Key, Key>> confirmed_edges(const std::vector<const MeasuredPair*>& pairs,
                                                 const OdometryNoiseScale& scale) {
  const double bound =
      boost::math::quantile(boost::math::chi_squared_distribution<double>(6.0), 0.99);
  std::set<std::pair<Key, Key>> confirmed;
  if (scale.translation <= 0) return {};
  for (const MeasuredPair* p : pairs) {
    Chain scaled = p->odometry;
    scaled.relative.translation() *= scale.length;
    const auto [t, r] = whitened_difference(scaled, p->registered);
    const double chi2 =
        (t.squaredNorm() + r.squaredNorm()) / (scale.translation * scale.translation);
    if (chi2 > bound) continue;
    const char robot = key_robot(p->first);
    for (std::uint64_t k = key_index(p->first); k < key_index(p->last); ++k) {
      confirmed.insert({make_key(robot, k), make_key(robot, k + 1)});
    }
  }
  return {confirmed.begin(), confirmed.end()};
}

}  // namespace

std::vector<OdometryNoiseScale> measure_odometry_noise(
    const PoseGraph& graph, const std::vector<SubmapConstraint>& constraints) {
  std::map<std::pair<Key, Key>, const PoseGraphEdge*> odometry_edge;
  std::set<char> robots;
  for (const PoseGraphEdge& e : graph.edges) {
    if (e.kind != EdgeKind::kOdometry) continue;
    odometry_edge.emplace(std::make_pair(e.from, e.to), &e);
    robots.insert(key_robot(e.from));
  }
  std::vector<MeasuredPair> measured;
  std::vector<char> robot_of;
  for (const SubmapConstraint& c : constraints) {
    if (c.edge.is_inter_robot() || c.edge.from == c.edge.to) continue;
    const bool forward = key_index(c.edge.from) < key_index(c.edge.to);
    const Key first = forward ? c.edge.from : c.edge.to;
    const Key last = forward ? c.edge.to : c.edge.from;
    const std::optional<Chain> chain = odometry_chain(odometry_edge, first, last);
    if (!chain) continue;
    measured.push_back(
        {*chain, forward ? c.edge.measurement : c.edge.measurement.inverse(), first, last});
    robot_of.push_back(key_robot(first));
  }
  std::vector<OdometryNoiseScale> scales;
  if (measured.size() < kMinPairs) return scales;
  std::vector<const MeasuredPair*> all;
  for (const MeasuredPair& p : measured) all.push_back(&p);
  const double pooled_length = length_scale(all);
  const double pooled = scale_of(differences(all, pooled_length));
  for (const char robot : robots) {
    std::vector<const MeasuredPair*> own;
    for (std::size_t k = 0; k < measured.size(); ++k) {
      if (robot_of[k] == robot) own.push_back(&measured[k]);
    }
    OdometryNoiseScale s{robot, own.size(), pooled, pooled, pooled_length, {}};
    if (own.size() >= kMinPairs) {
      s.length = length_scale(own);
      s.translation = s.rotation = scale_of(differences(own, s.length));
    }
    s.confirmed = confirmed_edges(own, s);
    scales.push_back(s);
  }
  return scales;
}

void set_odometry_noise(PoseGraph& graph, const PoseGraph& assumed,
                        const std::vector<OdometryNoiseScale>& scales) {
  std::map<char, const OdometryNoiseScale*> of_robot;
  std::set<std::pair<Key, Key>> confirmed;
  for (const OdometryNoiseScale& s : scales) {
    of_robot[s.robot] = &s;
    confirmed.insert(s.confirmed.begin(), s.confirmed.end());
  }
  for (std::size_t e = 0; e < assumed.edges.size() && e < graph.edges.size(); ++e) {
    const PoseGraphEdge& given = assumed.edges[e];
    if (given.kind != EdgeKind::kOdometry) continue;
    const auto it = of_robot.find(key_robot(given.from));
    // A scale of 0 is two measurements that agree to rounding: nothing to weigh them by.
    if (it == of_robot.end() || it->second->translation <= 0 || it->second->rotation <= 0) continue;
    const double t = it->second->translation, r = it->second->rotation;
    graph.edges[e].measurement.translation() = it->second->length * given.measurement.translation();
    Eigen::Matrix<double, 6, 6>& information = graph.edges[e].information;
    information = given.information;
    if (confirmed.count({given.from, given.to}) == 0) continue;
    information.topLeftCorner<3, 3>() /= t * t;
    information.bottomRightCorner<3, 3>() /= r * r;
    information.topRightCorner<3, 3>() /= t * r;
    information.bottomLeftCorner<3, 3>() /= t * r;
  }
}

}  // namespace mm::pipeline
