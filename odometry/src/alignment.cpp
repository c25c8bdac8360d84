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
#include <optional>

#include "multimesh/odometry/odometry.h"

namespace mm::odometry {
namespace {

using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

// Robust scales never fall below these: half a millimetre (below any depth sensor's noise) and
// 1/1000 of the intensity range (below 8-bit quantisation), so exact synthetic data stays finite.
constexpr double kMinGeometricScale = 5e-4;
constexpr double kMinPhotometricScale = 1e-3;
// Rows per block of the parallel sums; blocks are summed in order, so the sums do not depend on
// how TBB schedules them.
constexpr int kRowsPerBlock = 8;
// The robust scales are medians of at most about this many residuals (every k-th pixel's): the
// median's relative standard error is then about 1 %, and a full sort of 60,000 per step cost a
// tenth of the tracking time.
constexpr std::size_t kScaleSamples = 8192;

// A Jacobian row in 8 floats, the last two zero: whole vector registers, so that the block sums
// below vectorise.
struct alignas(16) Jacobian {
  float v[8] = {};
};

struct Sample {
  Jacobian geometric_jacobian, photometric_jacobian;
  float geometric_residual = 0, photometric_residual = 0;
  float depth_noise = 1;  ///< the pair's depth noise relative to that at 1 m (residuals are / it)
  bool geometric = false, photometric = false;
};

// One term's normal equations over a block of rows, in float (a few thousand terms; the blocks'
// sums are in double). Each pixel adds column j of w J J' as the 8 products (w J_k) J_j, k = 0..7,
// and w r J to b: the products Eigen's (w J) J' and (w r) J form, element for element, so the
// sums are bit for bit those of the Matrix6f they replace, in whole vector registers (Eigen does
// not vectorise 6-element columns).
struct alignas(16) BlockSums {
  float H[6][8] = {};
  float b[8] = {};

  void add(const Jacobian& J, float wt, float r) {
    float a[8];
    for (int k = 0; k < 8; ++k) a[k] = wt * J.v[k];
    for (int j = 0; j < 6; ++j) {
      for (int k = 0; k < 8; ++k) H[j][k] += a[k] * J.v[j];
    }
    const float wr = wt * r;
    for (int k = 0; k < 8; ++k) b[k] += wr * J.v[k];
  }
  Matrix6d hessian() const {
    Matrix6d out;
    for (int j = 0; j < 6; ++j) {
      for (int k = 0; k < 6; ++k) out(k, j) = double(H[j][k]);
    }
    return out;
  }
  Vector6d gradient() const {
    Vector6d out;
    for (int k = 0; k < 6; ++k) out(k) = double(b[k]);
    return out;
  }
};

struct NormalEquations {
  Matrix6d geometric_H = Matrix6d::Zero(), photometric_H = Matrix6d::Zero();
  Vector6d geometric_b = Vector6d::Zero(), photometric_b = Vector6d::Zero();
  double geometric_sq = 0, photometric_sq = 0, depth_sum = 0;
  std::size_t pairs = 0;  ///< points paired by association, whatever their weight
  std::size_t inliers = 0, photometric_pairs = 0;

  void add(const NormalEquations& o) {
    pairs += o.pairs;
    geometric_H += o.geometric_H;
    photometric_H += o.photometric_H;
    geometric_b += o.geometric_b;
    photometric_b += o.photometric_b;
    geometric_sq += o.geometric_sq;
    photometric_sq += o.photometric_sq;
    depth_sum += o.depth_sum;
    inliers += o.inliers;
    photometric_pairs += o.photometric_pairs;
  }
};

// Bilinear interpolation at (x, y), the four weights computed once for all the images sampled
// there (intensity and its two gradients).
struct BilinearAt {
  BilinearAt(int width, float x, float y)
      : i(std::size_t(int(y)) * width + int(x)), w(width), a(x - int(x)), b(y - int(y)) {}
  float of(const float* image) const {
    const float* p = image + i;
    return (1 - b) * ((1 - a) * p[0] + a * p[1]) + b * ((1 - a) * p[w] + a * p[w + 1]);
  }
  std::size_t i;
  int w;
  float a, b;
};

// (d, q x d), written out: Eigen's vectorised cross product of two Vector3f loads 16 bytes of
// each 12-byte vector (GCC warns, and AddressSanitizer may stop at it).
void jacobian_of(const Eigen::Vector3f& q, const Eigen::Vector3f& d, Jacobian& J) {
  J.v[0] = d.x();
  J.v[1] = d.y();
  J.v[2] = d.z();
  J.v[3] = q.y() * d.z() - q.z() * d.y();
  J.v[4] = q.z() * d.x() - q.x() * d.z();
  J.v[5] = q.x() * d.y() - q.y() * d.x();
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

/// The robust scales of the two terms' residuals; 0 = not measured yet.
struct RobustScales {
  double geometric = 0, photometric = 0;
};

// What linearising one pixel of the current frame at a pose reads, copied out of the levels and
// options: held in registers over a block's loop, where members read through references would be
// reloaded after every store of a residual.
struct PixelModel {
  Eigen::Matrix3f R;
  Eigen::Vector3f t;
  float fx, fy, cx, cy;
  int width, height;  ///< of the reference level
  double max_pair_distance, max_pair_distance_sq, depth_noise_exponent;
  float cos_max_angle;
  bool photometric;
  const Eigen::Vector3f *cur_points, *cur_normals, *ref_points, *ref_normals;
  const float *cur_intensity, *ref_intensity, *ref_gradient_u, *ref_gradient_v;

  /// The pixel's point-to-plane and photometric residuals and Jacobians at (R, t).
  void linearise(std::size_t i, Sample& s) const;
};

// One Gauss-Newton pass per call, fused: each pixel is linearised and added to the normal
// equations at once, weighted at the scales measured from the previous pass's residuals
// (iteratively reweighted least squares with the scale one step behind), so that no per-pixel
// Jacobians are stored and read back.
class LevelAligner {
 public:
  LevelAligner(const PyramidLevel& reference, const PyramidLevel& current,
               const OdometryOptions& options, RobustScales scales)
      : ref_(reference),
        cur_(current),
        o_(options),
        has_colour_(!reference.intensity.empty() && !current.intensity.empty()),
        photometric_(options.photometric && has_colour_),
        cos_max_angle_(std::cos(options.max_normal_angle_deg * M_PI / 180.0)),
        scales_(scales),
        geometric_abs_(current.points.size()),
        photometric_abs_(current.points.size()) {}

  /// The normal equations at T. With no scales yet (the coarsest level's first pass), the
  /// residuals at T are measured first.
  NormalEquations linearise(const Pose& T);
  RobustScales scales() const { return scales_; }
  /// Whether the photometric term is linearised (it needs colour in both frames).
  void set_photometric(bool on) { photometric_ = on && has_colour_; }
  std::size_t geometric_samples() const;

 private:
  NormalEquations pass(const Pose& T, bool accumulate);
  void add_block(const Eigen::Matrix3f& R, const Eigen::Vector3f& t, int block, bool accumulate,
                 NormalEquations& eq);
  PixelModel pixel_model(const Eigen::Matrix3f& R, const Eigen::Vector3f& t) const;
  void measure_scales();

  const PyramidLevel& ref_;
  const PyramidLevel& cur_;
  const OdometryOptions& o_;
  const bool has_colour_;
  bool photometric_;
  const float cos_max_angle_;
  RobustScales scales_;
  // |residual| of each pixel at the last pass, -1 where the term has none.
  std::vector<float> geometric_abs_, photometric_abs_;
  std::vector<float> scratch_;
};

void PixelModel::linearise(std::size_t i, Sample& s) const {
  s.geometric = s.photometric = false;
  const Eigen::Vector3f& p = cur_points[i];
  if (p.z() <= 0) return;
  const Eigen::Vector3f q = R * p + t;
  if (q.z() <= 0) return;
  const float x = fx * q.x() / q.z() + cx;
  const float y = fy * q.y() / q.z() + cy;
  // Nearest pixel; x, y >= -0.5 here, so flooring x + 0.5 rounds (lround is a library call).
  if (x < -0.5f || y < -0.5f) return;
  const int u = int(x + 0.5f), v = int(y + 0.5f);
  if (u >= width || v >= height) return;
  const std::size_t j = std::size_t(v) * width + u;
  const Eigen::Vector3f& target = ref_points[j];
  if (target.z() <= 0 || std::abs(target.z() - q.z()) > max_pair_distance) return;
  const Eigen::Vector3f& n = ref_normals[j];
  const Eigen::Vector3f& n_cur = cur_normals[i];
  if (n_cur.z() != 0 && n.z() != 0 && (q - target).squaredNorm() < max_pair_distance_sq &&
      (R * n_cur).dot(n) > cos_max_angle) {
    // Structured-light depth noise grows as z^2 (disparity noise of a fixed fraction of a pixel):
    // each residual is measured in units of its own noise, relative to that at 1 m.
    const float noise =
        depth_noise_exponent == 2 ? q.z() * q.z() : std::pow(q.z(), depth_noise_exponent);
    s.geometric = true;
    s.depth_noise = noise;
    s.geometric_residual = n.dot(q - target) / noise;
    jacobian_of(q, n, s.geometric_jacobian);
    for (float& J : s.geometric_jacobian.v) J /= noise;  // the padding stays 0
  }
  if (!photometric || x < 0 || y < 0 || x >= width - 1 || y >= height - 1) return;
  const BilinearAt at(width, x, y);
  const float gu = at.of(ref_gradient_u), gv = at.of(ref_gradient_v);
  const float iz = 1.0f / q.z();
  const Eigen::Vector3f g(gu * fx * iz, gv * fy * iz,
                          -(gu * fx * q.x() + gv * fy * q.y()) * iz * iz);
  s.photometric = true;
  s.photometric_residual = at.of(ref_intensity) - cur_intensity[i];
  jacobian_of(q, g, s.photometric_jacobian);
}

PixelModel LevelAligner::pixel_model(const Eigen::Matrix3f& R, const Eigen::Vector3f& t) const {
  const PinholeCamera& c = ref_.camera;
  PixelModel m;
  m.R = R;
  m.t = t;
  m.fx = float(c.fx);
  m.fy = float(c.fy);
  m.cx = float(c.cx);
  m.cy = float(c.cy);
  m.width = c.width;
  m.height = c.height;
  m.max_pair_distance = o_.max_pair_distance;
  m.max_pair_distance_sq = o_.max_pair_distance * o_.max_pair_distance;
  m.depth_noise_exponent = o_.depth_noise_exponent;
  m.cos_max_angle = cos_max_angle_;
  m.photometric = photometric_;
  m.cur_points = cur_.points.data();
  m.cur_normals = cur_.normals.data();
  m.ref_points = ref_.points.data();
  m.ref_normals = ref_.normals.data();
  m.cur_intensity = photometric_ ? cur_.intensity.data.data() : nullptr;
  m.ref_intensity = photometric_ ? ref_.intensity.data.data() : nullptr;
  m.ref_gradient_u = photometric_ ? ref_.gradient_u.data.data() : nullptr;
  m.ref_gradient_v = photometric_ ? ref_.gradient_v.data.data() : nullptr;
  return m;
}

NormalEquations LevelAligner::linearise(const Pose& T) {
  if (scales_.geometric == 0) pass(T, false);
  return pass(T, true);
}

NormalEquations LevelAligner::pass(const Pose& T, bool accumulate) {
  const Eigen::Matrix3f R = T.linear().cast<float>();
  const Eigen::Vector3f t = T.translation().cast<float>();
  const int blocks = (cur_.camera.height + kRowsPerBlock - 1) / kRowsPerBlock;
  std::vector<NormalEquations> partial(accumulate ? blocks : 0);
  tbb::parallel_for(0, blocks, [&](int block) {
    NormalEquations unused;
    add_block(R, t, block, accumulate, accumulate ? partial[block] : unused);
  });
  NormalEquations total;
  for (const NormalEquations& eq : partial) total.add(eq);
  measure_scales();
  return total;
}

void LevelAligner::add_block(const Eigen::Matrix3f& R, const Eigen::Vector3f& t, int block,
                             bool accumulate, NormalEquations& eq) {
  const std::size_t w = cur_.camera.width;
  const std::size_t end = std::min<std::size_t>(cur_.camera.height, (block + 1) * kRowsPerBlock);
  const double cg = o_.tukey_scales * scales_.geometric;
  const double cp = o_.tukey_scales * scales_.photometric;
  const double inv_var_g = accumulate ? 1.0 / (scales_.geometric * scales_.geometric) : 0;
  const double inv_var_p =
      accumulate ? o_.photometric_weight / (scales_.photometric * scales_.photometric) : 0;
  const PixelModel model = pixel_model(R, t);
  BlockSums geometric, photometric;
  Sample s;
  for (std::size_t i = std::size_t(block) * kRowsPerBlock * w; i < end * w; ++i) {
    model.linearise(i, s);
    geometric_abs_[i] = s.geometric ? std::abs(s.geometric_residual) : -1.0f;
    photometric_abs_[i] = s.photometric ? std::abs(s.photometric_residual) : -1.0f;
    if (!accumulate) continue;
    if (s.geometric) {
      ++eq.pairs;
      const float wt = float(tukey(s.geometric_residual, cg) * inv_var_g);
      if (wt > 0) {
        geometric.add(s.geometric_jacobian, wt, s.geometric_residual);
        const double metres = double(s.geometric_residual) * s.depth_noise;
        eq.geometric_sq += metres * metres;
        eq.depth_sum += cur_.points[i].z();
        ++eq.inliers;
      }
    }
    if (s.photometric) {
      const float wt = float(tukey(s.photometric_residual, cp) * inv_var_p);
      if (wt > 0) {
        photometric.add(s.photometric_jacobian, wt, s.photometric_residual);
        eq.photometric_sq += double(s.photometric_residual) * s.photometric_residual;
        ++eq.photometric_pairs;
      }
    }
  }
  eq.geometric_H += geometric.hessian();
  eq.photometric_H += photometric.hessian();
  eq.geometric_b += geometric.gradient();
  eq.photometric_b += photometric.gradient();
}

void LevelAligner::measure_scales() {
  const std::size_t stride = std::max<std::size_t>(1, geometric_abs_.size() / kScaleSamples);
  scratch_.clear();
  for (std::size_t i = 0; i < geometric_abs_.size(); i += stride) {
    if (geometric_abs_[i] >= 0) scratch_.push_back(geometric_abs_[i]);
  }
  scales_.geometric = robust_scale(scratch_, kMinGeometricScale);
  scratch_.clear();
  for (std::size_t i = 0; i < photometric_abs_.size(); i += stride) {
    if (photometric_abs_[i] >= 0) scratch_.push_back(photometric_abs_[i]);
  }
  scales_.photometric = robust_scale(scratch_, kMinPhotometricScale);
}

std::size_t LevelAligner::geometric_samples() const {
  std::size_t n = 0;
  for (std::size_t i = 0; i < cur_.points.size(); ++i) n += cur_.normals[i].z() != 0;
  return n;
}

// Translations in metres, rotations times the mean depth: a turn of w moves a point at depth d by
// about w d, so both blocks of the information are in metres.
Vector6d metric_scale(double mean_depth) {
  Vector6d scale;
  scale << 1, 1, 1, 1 / mean_depth, 1 / mean_depth, 1 / mean_depth;
  return scale;
}

double mean_depth_of(const NormalEquations& eq) {
  return eq.inliers ? eq.depth_sum / double(eq.inliers) : 1.0;
}

// Smallest over largest eigenvalue of the information in metric_scale's units.
double conditioning(const Matrix6d& H, double mean_depth) {
  const Vector6d scale = metric_scale(mean_depth);
  const Matrix6d S = scale.asDiagonal() * H * scale.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Matrix6d> solver(S, Eigen::EigenvaluesOnly);
  const double largest = solver.eigenvalues()(5);
  return largest > 0 ? std::max(0.0, solver.eigenvalues()(0)) / largest : 0;
}

// Keeps the photometric term only in the motions the geometry leaves unobserved: the eigenvectors
// of the point-to-plane information (in metric units) whose eigenvalue is below
// `degenerate_conditioning` of the largest. Colour that is not registered to depth (raw Kinect
// v1, 7-Scenes: another focal length and a 2.5 cm baseline) moves in the image by other amounts
// than the depth pixels it is attached to; on 7-Scenes the photometric term shrank the estimated
// turns to 0.89 of the truth (525 / 585, the two cameras' focal lengths). Where the geometry is
// degenerate (a flat wall slid along) there is nothing for such a bias to fight, and only the
// colour observes the motion. Returns whether any direction was degenerate.
bool restrict_photometric(NormalEquations& eq, double degenerate_conditioning) {
  const Vector6d scale = metric_scale(mean_depth_of(eq));
  const Matrix6d S = scale.asDiagonal() * eq.geometric_H * scale.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Matrix6d> solver(S);
  const double largest = solver.eigenvalues()(5);
  Matrix6d projector = Matrix6d::Zero();  // onto the degenerate directions, metric units
  for (int k = 0; k < 6; ++k) {
    if (largest <= 0 || solver.eigenvalues()(k) < degenerate_conditioning * largest) {
      projector += solver.eigenvectors().col(k) * solver.eigenvectors().col(k).transpose();
    }
  }
  // Back to the step's own units: xi = diag(scale) xi_metric.
  const Matrix6d M = scale.cwiseInverse().asDiagonal() * projector * scale.asDiagonal();
  eq.photometric_H = M * eq.photometric_H * M.transpose();
  eq.photometric_b = M * eq.photometric_b;
  return !projector.isZero();
}

struct Step {
  Vector6d xi;
  double chi2;  ///< xi' H xi in the information it was solved with: its size in its own sigmas
};

// Gauss-Newton step, lightly damped so that a direction no term observes (a flat wall without
// texture) keeps its guess instead of taking a step of rounding noise.
// With `rotation_only`, the step turns the camera and does not move it.

Step solve_step(const NormalEquations& eq, bool rotation_only) {
  const Matrix6d H = eq.geometric_H + eq.photometric_H;
  const double damping = 1e-6 * H.trace() / 6 + 1e-12;
  const Matrix6d damped = H + damping * Matrix6d::Identity();
  const Vector6d b = eq.geometric_b + eq.photometric_b;
  Step step;
  if (!rotation_only) {
    step.xi = -damped.ldlt().solve(b);
  } else {
    step.xi = Vector6d::Zero();
    step.xi.tail<3>() = -damped.bottomRightCorner<3, 3>().ldlt().solve(b.tail<3>());
  }
  step.chi2 = -step.xi.dot(b);
  return step;
}

Pose exp_left(const Vector6d& xi) {
  Pose step = Pose::Identity();
  const Eigen::Vector3d w = xi.tail<3>();
  if (w.norm() > 0) step.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
  step.translation() = xi.head<3>();
  return step;
}

// How far the colour holds the pose from the geometry's own optimum, in the geometry's
// information: at the joint optimum the two gradients cancel, and one Gauss-Newton step of the
// point-to-plane term alone would move the pose by -H_g^-1 b_g, a chi-square of b_g' H_g^-1 b_g.
// Terms that measure the same motion give a few times its 6 degrees of freedom; colour seen by
// another camera than the depth gives thousands (docs/odometry.md).
double colour_pull(const NormalEquations& eq) {
  const Matrix6d H = eq.geometric_H + 1e-9 * eq.geometric_H.trace() * Matrix6d::Identity();
  return eq.geometric_b.dot(H.ldlt().solve(eq.geometric_b));
}

void record_quality(const NormalEquations& eq, AlignmentResult& r) {
  r.pairs = eq.pairs;
  r.inliers = eq.inliers;
  r.photometric_pairs = eq.photometric_pairs;
  r.geometric_rms_m = eq.inliers ? std::sqrt(eq.geometric_sq / eq.inliers) : 0;
  r.photometric_rms =
      eq.photometric_pairs ? std::sqrt(eq.photometric_sq / eq.photometric_pairs) : 0;
  const double mean_depth = mean_depth_of(eq);
  r.conditioning = conditioning(eq.geometric_H + eq.photometric_H, mean_depth);
  r.geometric_conditioning = conditioning(eq.geometric_H, mean_depth);
}

}  // namespace

AlignmentResult align_frames(const RgbdPyramid& reference, const RgbdPyramid& current,
                             const Pose& guess, const OdometryOptions& options,
                             bool measure_colour_pull) {
  AlignmentResult result;
  Pose T = guess;
  const int levels = int(std::min(reference.levels.size(), current.levels.size()));
  RobustScales scales;  // each level starts from the coarser level's last scales
  // Once the geometry is found to observe every motion, the colour is not even linearised.
  bool photometric = options.photometric;
  for (int level = levels - 1; level >= 0; --level) {
    LevelAligner aligner(reference.levels[level], current.levels[level], options, scales);
    const int steps = options.iterations[std::size_t(levels - 1 - level)];
    // The first half of the coarsest level's steps only turn the camera: from frame to frame
    // the image moves mostly by the camera's turn, and a full step from afar would explain the
    // turn of a distant wall by a sideways move (a false minimum that keeps both).
    int rotation_steps = level == levels - 1 ? steps / 2 : 0;
    std::optional<NormalEquations> before_last_step;
    for (int k = 0; k < steps; ++k) {
      aligner.set_photometric(photometric);
      NormalEquations eq = aligner.linearise(T);
      if (eq.inliers + eq.photometric_pairs < 6) break;
      if (photometric && !options.photometric_in_all_directions) {
        photometric = restrict_photometric(eq, options.degenerate_conditioning);
      }
      bool rotation_only = k < rotation_steps;
      Step step = solve_step(eq, rotation_only);
      if (rotation_only && step.chi2 < options.step_noise_chi2) {
        // The turn is found: the full steps start from the same linearisation.
        rotation_steps = k;
        rotation_only = false;
        step = solve_step(eq, false);
      }
      T = exp_left(step.xi) * T;
      ++result.iterations;
      if (rotation_only) continue;
      if (step.chi2 < options.step_noise_chi2) {
        // What this linearisation measured holds at the final pose, within its noise. The
        // colour test reads the gradients' balance, which the last step moves, at the pose itself.
        if (!measure_colour_pull) before_last_step = eq;
        break;
      }
      const Vector6d& xi = step.xi;
      if (xi.head<3>().norm() + xi.tail<3>().norm() < options.convergence) break;
    }
    if (level == 0) {
      // The quality of the final pose: re-measured there unless the last step was within the
      // estimate's noise.
      if (!before_last_step) {
        aligner.set_photometric(photometric);
        before_last_step = aligner.linearise(T);
        if (photometric && !options.photometric_in_all_directions) {
          restrict_photometric(*before_last_step, options.degenerate_conditioning);
        }
      }
      const NormalEquations& eq = *before_last_step;
      record_quality(eq, result);
      result.samples = aligner.geometric_samples();
      if (measure_colour_pull && eq.photometric_pairs > 0) result.colour_pull = colour_pull(eq);
    }
    scales = aligner.scales();
  }
  result.T_reference_current = T;
  return result;
}

}  // namespace mm::odometry
