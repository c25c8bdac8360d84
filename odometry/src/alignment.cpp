// Hybrid point-to-plane + photometric Gauss-Newton. With the pose update T <- exp(xi) T,
// xi = (t, w), a current point p maps to q = T p in the reference camera and moves by t + w x q:
// - point-to-plane (Chen and Medioni; KinectFusion's projective pairing): r = n . (q - v) with v, n
//   the reference point and normal at q's pixel, so dr/dxi = (n, q x n);
// - photometric (Kerl, Sturm and Cremers' DVO): r = I_ref(pi(q)) - I_cur(u), so
//   dr/dxi = (g, q x g) with g = grad I_ref . d pi / d q, the intensity change per metre of q.
// Each term is weighted by Tukey's biweight at its own robust scale and divided by its robust
// variance, so the two add as measurements of their own noise.

#include "alignment.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>

#include "multimesh/odometry/odometry.h"

namespace mm::odometry {
namespace {

using Vector6f = Eigen::Matrix<float, 6, 1>;
using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// Robust scales never fall below these: half a millimetre (below any depth sensor's noise) and
// 1/1000 of the intensity range (below 8-bit quantisation), so exact synthetic data stays finite.
constexpr double kMinGeometricScale = 5e-4;
constexpr double kMinPhotometricScale = 1e-3;
// Rows per block of the parallel sums; blocks are summed in order, so the sums do not depend on
// how TBB schedules them.
constexpr int kRowsPerBlock = 8;

struct Sample {
  Vector6f geometric_jacobian, photometric_jacobian;
  float geometric_residual = 0, photometric_residual = 0;
  bool geometric = false, photometric = false;
};

struct NormalEquations {
  Matrix6d geometric_H = Matrix6d::Zero(), photometric_H = Matrix6d::Zero();
  Vector6d b = Vector6d::Zero();
  double geometric_sq = 0, photometric_sq = 0, depth_sum = 0;
  std::size_t inliers = 0, photometric_pairs = 0;

  void add(const NormalEquations& o) {
    geometric_H += o.geometric_H;
    photometric_H += o.photometric_H;
    b += o.b;
    geometric_sq += o.geometric_sq;
    photometric_sq += o.photometric_sq;
    depth_sum += o.depth_sum;
    inliers += o.inliers;
    photometric_pairs += o.photometric_pairs;
  }
};

float bilinear(const Image<float>& image, float x, float y) {
  const int u = int(x), v = int(y);
  const float a = x - u, b = y - v;
  return (1 - b) * ((1 - a) * image.at(u, v) + a * image.at(u + 1, v)) +
         b * ((1 - a) * image.at(u, v + 1) + a * image.at(u + 1, v + 1));
}

// Written out: Eigen's vectorised cross product of two Vector3f loads 16 bytes of each 12-byte
// vector (GCC warns, and AddressSanitizer may stop at it).
Vector6f jacobian_of(const Eigen::Vector3f& q, const Eigen::Vector3f& d) {
  Vector6f J;
  J << d.x(), d.y(), d.z(), q.y() * d.z() - q.z() * d.y(), q.z() * d.x() - q.x() * d.z(),
      q.x() * d.y() - q.y() * d.x();
  return J;
}

double tukey(double r, double c) {
  if (std::abs(r) >= c) return 0;
  const double x = r / c;
  return (1 - x * x) * (1 - x * x);
}

// 1.4826 x the median absolute residual: the standard deviation of Gaussian residuals.
double robust_scale(std::vector<float>& abs_residuals, double floor) {
  if (abs_residuals.empty()) return floor;
  auto mid = abs_residuals.begin() + abs_residuals.size() / 2;
  std::nth_element(abs_residuals.begin(), mid, abs_residuals.end());
  return std::max(floor, 1.4826 * double(*mid));
}

class LevelAligner {
 public:
  LevelAligner(const PyramidLevel& reference, const PyramidLevel& current,
               const OdometryOptions& options)
      : ref_(reference),
        cur_(current),
        o_(options),
        photometric_(options.photometric && !reference.intensity.empty() &&
                     !current.intensity.empty()),
        cos_max_angle_(std::cos(options.max_normal_angle_deg * M_PI / 180.0)),
        samples_(current.points.size()) {}

  void linearise(const Pose& T);
  NormalEquations accumulate();
  std::size_t geometric_samples() const;

 private:
  void linearise_pixel(const Eigen::Matrix3f& R, const Eigen::Vector3f& t, std::size_t i,
                       Sample& s) const;
  void robust_scales();

  const PyramidLevel& ref_;
  const PyramidLevel& cur_;
  const OdometryOptions& o_;
  const bool photometric_;
  const float cos_max_angle_;
  std::vector<Sample> samples_;
  std::vector<float> scratch_;
  double geometric_scale_ = kMinGeometricScale, photometric_scale_ = kMinPhotometricScale;
};

void LevelAligner::linearise_pixel(const Eigen::Matrix3f& R, const Eigen::Vector3f& t,
                                   std::size_t i, Sample& s) const {
  s.geometric = s.photometric = false;
  const Eigen::Vector3f& p = cur_.points[i];
  if (p.z() <= 0) return;
  const Eigen::Vector3f q = R * p + t;
  if (q.z() <= 0) return;
  const PinholeCamera& c = ref_.camera;
  const float x = float(c.fx) * q.x() / q.z() + float(c.cx);
  const float y = float(c.fy) * q.y() / q.z() + float(c.cy);
  const int u = int(std::lround(x)), v = int(std::lround(y));
  if (u < 0 || v < 0 || u >= c.width || v >= c.height) return;
  const std::size_t j = std::size_t(v) * c.width + u;
  const Eigen::Vector3f& target = ref_.points[j];
  if (target.z() <= 0 || std::abs(target.z() - q.z()) > o_.max_pair_distance) return;
  const Eigen::Vector3f& n = ref_.normals[j];
  const Eigen::Vector3f& n_cur = cur_.normals[i];
  if (n_cur.z() != 0 && n.z() != 0 && (q - target).norm() < o_.max_pair_distance &&
      (R * n_cur).dot(n) > cos_max_angle_) {
    s.geometric = true;
    s.geometric_residual = n.dot(q - target);
    s.geometric_jacobian = jacobian_of(q, n);
  }
  if (!photometric_ || x < 0 || y < 0 || x >= c.width - 1 || y >= c.height - 1) return;
  const float gu = bilinear(ref_.gradient_u, x, y), gv = bilinear(ref_.gradient_v, x, y);
  const float iz = 1.0f / q.z();
  const Eigen::Vector3f g(gu * float(c.fx) * iz, gv * float(c.fy) * iz,
                          -(gu * float(c.fx) * q.x() + gv * float(c.fy) * q.y()) * iz * iz);
  s.photometric = true;
  s.photometric_residual = bilinear(ref_.intensity, x, y) - cur_.intensity.data[i];
  s.photometric_jacobian = jacobian_of(q, g);
}

void LevelAligner::linearise(const Pose& T) {
  const Eigen::Matrix3f R = T.linear().cast<float>();
  const Eigen::Vector3f t = T.translation().cast<float>();
  const int w = cur_.camera.width;
  tbb::parallel_for(tbb::blocked_range<int>(0, cur_.camera.height),
                    [&](const tbb::blocked_range<int>& rows) {
                      for (int v = rows.begin(); v < rows.end(); ++v) {
                        for (int u = 0; u < w; ++u) {
                          const std::size_t i = std::size_t(v) * w + u;
                          linearise_pixel(R, t, i, samples_[i]);
                        }
                      }
                    });
  robust_scales();
}

void LevelAligner::robust_scales() {
  scratch_.clear();
  for (const Sample& s : samples_) {
    if (s.geometric) scratch_.push_back(std::abs(s.geometric_residual));
  }
  geometric_scale_ = robust_scale(scratch_, kMinGeometricScale);
  scratch_.clear();
  for (const Sample& s : samples_) {
    if (s.photometric) scratch_.push_back(std::abs(s.photometric_residual));
  }
  photometric_scale_ = robust_scale(scratch_, kMinPhotometricScale);
}

NormalEquations LevelAligner::accumulate() {
  const int w = cur_.camera.width, h = cur_.camera.height;
  const int blocks = (h + kRowsPerBlock - 1) / kRowsPerBlock;
  std::vector<NormalEquations> partial(blocks);
  const double cg = o_.tukey_scales * geometric_scale_, cp = o_.tukey_scales * photometric_scale_;
  const double inv_var_g = 1.0 / (geometric_scale_ * geometric_scale_);
  const double inv_var_p = o_.photometric_weight / (photometric_scale_ * photometric_scale_);
  tbb::parallel_for(0, blocks, [&](int block) {
    NormalEquations& eq = partial[block];
    const int end = std::min(h, (block + 1) * kRowsPerBlock);
    for (std::size_t i = std::size_t(block) * kRowsPerBlock * w; i < std::size_t(end) * w; ++i) {
      const Sample& s = samples_[i];
      if (s.geometric) {
        const double wt = tukey(s.geometric_residual, cg) * inv_var_g;
        if (wt > 0) {
          const Vector6d J = s.geometric_jacobian.cast<double>();
          eq.geometric_H.selfadjointView<Eigen::Upper>().rankUpdate(J, wt);
          eq.b += wt * s.geometric_residual * J;
          eq.geometric_sq += double(s.geometric_residual) * s.geometric_residual;
          eq.depth_sum += cur_.points[i].z();
          ++eq.inliers;
        }
      }
      if (s.photometric) {
        const double wt = tukey(s.photometric_residual, cp) * inv_var_p;
        if (wt > 0) {
          const Vector6d J = s.photometric_jacobian.cast<double>();
          eq.photometric_H.selfadjointView<Eigen::Upper>().rankUpdate(J, wt);
          eq.b += wt * s.photometric_residual * J;
          eq.photometric_sq += double(s.photometric_residual) * s.photometric_residual;
          ++eq.photometric_pairs;
        }
      }
    }
  });
  NormalEquations total;
  for (const NormalEquations& eq : partial) total.add(eq);
  total.geometric_H = total.geometric_H.selfadjointView<Eigen::Upper>();
  total.photometric_H = total.photometric_H.selfadjointView<Eigen::Upper>();
  return total;
}

std::size_t LevelAligner::geometric_samples() const {
  std::size_t n = 0;
  for (std::size_t i = 0; i < cur_.points.size(); ++i) n += cur_.normals[i].z() != 0;
  return n;
}

// Smallest over largest eigenvalue, rotations scaled by the mean depth so that both blocks are in
// metres (a turn of w moves a point at depth d by about w d).
double conditioning(const Matrix6d& H, double mean_depth) {
  Vector6d scale;
  scale << 1, 1, 1, 1 / mean_depth, 1 / mean_depth, 1 / mean_depth;
  const Matrix6d S = scale.asDiagonal() * H * scale.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Matrix6d> solver(S, Eigen::EigenvaluesOnly);
  const double largest = solver.eigenvalues()(5);
  return largest > 0 ? std::max(0.0, solver.eigenvalues()(0)) / largest : 0;
}

// Gauss-Newton step, lightly damped so that a direction no term observes (a flat wall without
// texture) keeps its guess instead of taking a step of rounding noise.
// With `rotation_only`, the step turns the camera and does not move it.
Vector6d solve_step(const NormalEquations& eq, bool rotation_only) {
  const Matrix6d H = eq.geometric_H + eq.photometric_H;
  const double damping = 1e-6 * H.trace() / 6 + 1e-12;
  const Matrix6d damped = H + damping * Matrix6d::Identity();
  if (!rotation_only) return -damped.ldlt().solve(eq.b);
  Vector6d xi = Vector6d::Zero();
  xi.tail<3>() = -damped.bottomRightCorner<3, 3>().ldlt().solve(eq.b.tail<3>());
  return xi;
}

Pose exp_left(const Vector6d& xi) {
  Pose step = Pose::Identity();
  const Eigen::Vector3d w = xi.tail<3>();
  if (w.norm() > 0) step.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
  step.translation() = xi.head<3>();
  return step;
}

void record_quality(const NormalEquations& eq, AlignmentResult& r) {
  r.inliers = eq.inliers;
  r.photometric_pairs = eq.photometric_pairs;
  r.geometric_rms_m = eq.inliers ? std::sqrt(eq.geometric_sq / eq.inliers) : 0;
  r.photometric_rms =
      eq.photometric_pairs ? std::sqrt(eq.photometric_sq / eq.photometric_pairs) : 0;
  const double mean_depth = eq.inliers ? eq.depth_sum / eq.inliers : 1.0;
  r.conditioning = conditioning(eq.geometric_H + eq.photometric_H, mean_depth);
  r.geometric_conditioning = conditioning(eq.geometric_H, mean_depth);
}

}  // namespace

AlignmentResult align_frames(const RgbdPyramid& reference, const RgbdPyramid& current,
                             const Pose& guess, const OdometryOptions& options) {
  AlignmentResult result;
  Pose T = guess;
  const int levels = int(std::min(reference.levels.size(), current.levels.size()));
  for (int level = levels - 1; level >= 0; --level) {
    LevelAligner aligner(reference.levels[level], current.levels[level], options);
    const int steps = options.iterations[std::size_t(levels - 1 - level)];
    NormalEquations eq;
    for (int k = 0; k < steps; ++k) {
      aligner.linearise(T);
      eq = aligner.accumulate();
      if (eq.inliers + eq.photometric_pairs < 6) break;
      // The first half of the coarsest level's steps only turn the camera: from frame to frame
      // the image moves mostly by the camera's turn, and a full step from afar would explain the
      // turn of a distant wall by a sideways move (a false minimum that keeps both).
      const bool rotation_only = level == levels - 1 && k < steps / 2;
      const Vector6d xi = solve_step(eq, rotation_only);
      T = exp_left(xi) * T;
      ++result.iterations;
      if (!rotation_only && xi.head<3>().norm() + xi.tail<3>().norm() < options.convergence) break;
    }
    if (level == 0) {
      // The quality of the final pose, not of the one before the last step.
      aligner.linearise(T);
      record_quality(aligner.accumulate(), result);
      result.samples = aligner.geometric_samples();
    }
  }
  result.T_reference_current = T;
  return result;
}

}  // namespace mm::odometry
