#include "multimesh/registration/icp.h"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <vector>

namespace mm::registration {
namespace {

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
    while (depth.width > o.max_width && depth.width >= 2 && depth.height >= 2)
      halve(depth, camera, o);
    depth_ = std::move(depth);
    camera_ = camera;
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

/// Normal equations of one iteration: J^T J and J^T r over the pairs, with the update xi =
/// (omega, v) acting on the left, T <- exp(xi) T, in the target frame.
struct NormalEquations {
  Eigen::Matrix<double, 6, 6> JtJ = Eigen::Matrix<double, 6, 6>::Zero();
  Eigen::Matrix<double, 6, 1> Jtr = Eigen::Matrix<double, 6, 1>::Zero();
  std::size_t pairs = 0;
  double squared_residuals = 0;
  double depth_sum = 0;  ///< of the paired points, for the scale of the rotation columns
};

/// A sample paired with a target point: q = T s in the target frame, the target's normal n, and
/// the point-to-plane residual r = n . (q - p).
struct Pair {
  Eigen::Vector3d q;
  Eigen::Vector3d n;
  double r;
};

/// Pairs every sample with the target point it projects onto (nearest pixel), within the gate and
/// with normals that agree. `pairs` is refilled, so its memory serves every iteration.
void associate(const SurfaceMap& target, const SurfaceMap& source,
               const std::vector<std::size_t>& samples, const Pose& T, double gate,
               double min_normal_cos, std::vector<Pair>& pairs) {
  pairs.clear();
  const PinholeCamera& cam = target.camera();
  for (std::size_t i : samples) {
    const Eigen::Vector3d q = T * source.point(i);
    if (q.z() <= 0) continue;
    const Eigen::Vector2d px = cam.project(q);
    const int u = int(std::lround(px.x())), v = int(std::lround(px.y()));
    if (u < 0 || v < 0 || u >= cam.width || v >= cam.height) continue;
    const std::size_t t = target.index(u, v);
    if (!target.has_normal(t)) continue;
    const Eigen::Vector3d p = target.point(t);
    const Eigen::Vector3d& n = target.normal(t);
    if ((q - p).squaredNorm() > gate * gate) continue;
    if ((T.linear() * source.normal(i)).dot(n) < min_normal_cos) continue;
    pairs.push_back({q, n, n.dot(q - p)});
  }
}

/// Robust scale of the residuals: 1.4826 times their median absolute value (a Gaussian's sigma).
/// `scratch` holds the absolute values.
double residual_scale(const std::vector<Pair>& pairs, std::vector<double>& scratch) {
  scratch.resize(pairs.size());
  for (std::size_t k = 0; k < pairs.size(); ++k) scratch[k] = std::abs(pairs[k].r);
  std::nth_element(scratch.begin(), scratch.begin() + scratch.size() / 2, scratch.end());
  return 1.4826 * scratch[scratch.size() / 2];
}

/// Tukey's biweight at `c` scales: residuals beyond it (other surfaces, occlusion edges, the
/// noise's far tails) get no weight, and the weights fall smoothly so the pairing can change
/// between iterations without a jump in the cost.
double tukey_weight(double r, double c) {
  if (std::abs(r) >= c) return 0.0;
  const double x = 1.0 - (r / c) * (r / c);
  return x * x;
}

/// Linearises the weighted point-to-plane residuals. With q(xi) = q + omega x q + v:
/// dr/domega = (q x n)^T, dr/dv = n^T.
NormalEquations linearise(const std::vector<Pair>& pairs, const IcpOptions& o,
                          std::vector<double>& scratch) {
  NormalEquations eq;
  if (pairs.empty()) return eq;
  const double c = o.tukey_scales * std::max(residual_scale(pairs, scratch), 1e-6);
  for (const Pair& pair : pairs) {
    const double w = tukey_weight(pair.r, c);
    if (w == 0) continue;
    Eigen::Matrix<double, 6, 1> J;
    J << pair.q.cross(pair.n), pair.n;
    eq.JtJ.selfadjointView<Eigen::Upper>().rankUpdate(J, w);
    eq.Jtr += w * J * pair.r;
    eq.squared_residuals += pair.r * pair.r;
    eq.depth_sum += pair.q.z();
    ++eq.pairs;
  }
  eq.JtJ = eq.JtJ.selfadjointView<Eigen::Upper>();
  return eq;
}

/// The smallest eigenvalue of J^T J / pairs with the rotation columns (q x n, metres) divided by
/// the mean depth so that both halves are unitless: 0.006 for the tests' room corner, 0 to
/// rounding when some motion slides the source along the surfaces (one plane).
double conditioning(const NormalEquations& eq) {
  const double length = eq.depth_sum / double(eq.pairs);
  Eigen::Matrix<double, 6, 1> scale;
  scale << Eigen::Vector3d::Constant(1.0 / length), Eigen::Vector3d::Ones();
  const Eigen::Matrix<double, 6, 6> normalised =
      scale.asDiagonal() * eq.JtJ * scale.asDiagonal() / double(eq.pairs);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> solver(normalised,
                                                                    Eigen::EigenvaluesOnly);
  return solver.eigenvalues()[0];
}

/// The left perturbation that takes `from` to `to`: (omega, v) with to = exp(omega, v) from, to
/// first order in v (the prior needs no more: its poses are millimetres apart).
Eigen::Matrix<double, 6, 1> left_difference(const Pose& to, const Pose& from) {
  const Pose D = to * from.inverse();
  const Eigen::AngleAxisd aa(D.linear());
  Eigen::Matrix<double, 6, 1> delta;
  delta << aa.angle() * aa.axis(), D.translation();
  return delta;
}

/// One Gauss-Newton step of the maximum a posteriori pose: the pairs' point-to-plane residuals,
/// each of variance (mean squared residual) x residual_correlation, and a Gaussian prior on the
/// starting pose. The prior holds the directions the surfaces constrain weakly (a corridor's
/// length) at the start instead of letting small systematic residuals slide them; without one,
/// the step is damped by a millionth of the matrix's trace for the same purpose.
Eigen::Matrix<double, 6, 1> gauss_newton_step(const NormalEquations& eq, const Pose& T,
                                              const Pose& T_start, const IcpOptions& o) {
  if (o.prior_translation_sigma <= 0 || o.prior_rotation_sigma <= 0) {
    Eigen::Matrix<double, 6, 6> A = eq.JtJ;
    A.diagonal().array() += 1e-6 * eq.JtJ.trace();
    return A.ldlt().solve(-eq.Jtr);
  }
  const double variance =
      std::max(eq.squared_residuals / double(eq.pairs), 1e-12) * o.residual_correlation;
  Eigen::Matrix<double, 6, 1> prior;
  prior << Eigen::Vector3d::Constant(1.0 / (o.prior_rotation_sigma * o.prior_rotation_sigma)),
      Eigen::Vector3d::Constant(1.0 / (o.prior_translation_sigma * o.prior_translation_sigma));
  Eigen::Matrix<double, 6, 6> A = eq.JtJ / variance;
  A.diagonal() += prior;
  const Eigen::Matrix<double, 6, 1> b =
      eq.Jtr / variance + prior.cwiseProduct(left_difference(T, T_start));
  return A.ldlt().solve(-b);
}

/// The information of the pose measured by the pairs (see IcpResult::information). The normal
/// equations are over the left update (omega, v) in the target frame; a right update (phi, rho)
/// in the source frame is the same motion when omega = R phi and v = R rho + t x (R phi), so the
/// information over (rho, phi) is A^T (J^T J / variance) A with that linear map A.
Eigen::Matrix<double, 6, 6> measured_information(const NormalEquations& eq, const Pose& T,
                                                 const IcpOptions& o) {
  const double variance =
      std::max(eq.squared_residuals / double(eq.pairs), 1e-12) * o.residual_correlation;
  const Eigen::Matrix3d R = T.linear();
  const Eigen::Vector3d t = T.translation();
  Eigen::Matrix3d t_cross;
  t_cross << 0, -t.z(), t.y(), t.z(), 0, -t.x(), -t.y(), t.x(), 0;
  Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Zero();
  A.block<3, 3>(0, 3) = R;            // omega from phi
  A.block<3, 3>(3, 0) = R;            // v from rho
  A.block<3, 3>(3, 3) = t_cross * R;  // v from phi
  return A.transpose() * (eq.JtJ / variance) * A;
}

/// The update of linearise's model: turn by omega, then move by v (both in the target frame).
Pose exp_se3_left(const Eigen::Matrix<double, 6, 1>& xi) {
  Pose step = Pose::Identity();
  const Eigen::Vector3d omega = xi.head<3>();
  const double angle = omega.norm();
  if (angle > 0) step.linear() = Eigen::AngleAxisd(angle, omega / angle).toRotationMatrix();
  step.translation() = xi.tail<3>();
  return step;
}

}  // namespace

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

  IcpResult result;
  result.T_target_source = T_target_source;
  result.samples = samples.size();
  const double min_normal_cos = std::cos(options.max_normal_angle_deg * M_PI / 180.0);
  double gate = options.initial_gate;
  // Reused by every iteration instead of allocated anew (the 251 synthetic closures, one thread:
  // 10.4 -> 10.1 s, same poses).
  std::vector<Pair> pairs;
  pairs.reserve(samples.size());
  std::vector<double> scratch;
  for (int it = 0; it < options.max_iterations; ++it) {
    associate(target_map, source_map, samples, result.T_target_source, gate, min_normal_cos, pairs);
    const NormalEquations eq = linearise(pairs, options, scratch);
    result.iterations = it + 1;
    result.correspondences = eq.pairs;
    result.rms = eq.pairs ? std::sqrt(eq.squared_residuals / double(eq.pairs)) : 0.0;
    if (eq.pairs < 6) break;  // fewer pairs than unknowns
    result.conditioning = conditioning(eq);
    result.information = measured_information(eq, result.T_target_source, options);
    const Eigen::Matrix<double, 6, 1> xi =
        gauss_newton_step(eq, result.T_target_source, T_target_source, options);
    if (!xi.allFinite()) break;
    result.T_target_source = exp_se3_left(xi) * result.T_target_source;
    const bool gate_final = gate <= options.final_gate;
    if (gate_final && xi.head<3>().norm() < options.convergence &&
        xi.tail<3>().norm() < options.convergence) {
      result.converged = true;
      break;
    }
    gate = std::max(gate * options.gate_shrink, options.final_gate);
  }
  result.overlap = samples.empty() ? 0.0 : double(result.correspondences) / double(samples.size());
  return result;
}

}  // namespace mm::registration
