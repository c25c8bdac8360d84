#pragma once
// Point-to-plane ICP between two depth frames of one camera (Chen and Medioni, 1992), with
// projective data association as in KinectFusion (Newcombe et al., 2011). It refines a relative
// pose that is already close, such as a loop closure a front end measured: it is not a global
// registration and does not look for a pose from scratch.

#include <Eigen/Core>
#include <cstddef>

#include "multimesh/data/camera.h"
#include "multimesh/data/image.h"
#include "multimesh/data/pose.h"

namespace mm::registration {

struct IcpOptions {
  /// Frames wider than this are averaged down 2x2 (valid depths only) until they are not: a
  /// 640 x 480 frame is registered at 320 x 240, where 5 x 5 normals span a few centimetres.
  int max_width = 320;
  int source_stride = 2;  ///< every stride-th source pixel in u and v is a sample
  int normal_radius = 2;  ///< normals fit the points of a (2r+1)^2 window (least squares plane)
  int max_iterations = 30;
  /// A sample pairs with the target pixel it projects to if the two points are closer than the
  /// gate. The gate starts at `initial_gate` and shrinks by `gate_shrink` each iteration down to
  /// `final_gate` (metres), so that a few-centimetre start converges and the end ignores
  /// occlusion edges and the other side of thin objects.
  /// 3 cm at the end: with Kinect-like noise (1 cm at 2.5 m, in both frames) a 1.5 cm gate cuts
  /// into true pairs and left 1.4 mm of error where 3 cm leaves 0.5 mm (tests/test_registration).
  double initial_gate = 0.05;
  double final_gate = 0.03;
  double gate_shrink = 0.7;
  double max_normal_angle_deg = 30.0;  ///< between the two points' normals
  /// Pairs are weighted by Tukey's biweight at this many robust scales (1.4826 x the median
  /// absolute residual) of the iteration's residuals.
  double tukey_scales = 4.685;
  double min_depth = 0.1;  ///< metres; other depths are not used
  double max_depth = 4.0;
  /// Neighbours whose depth differs from the centre's by more than this fraction of it are not
  /// on the same surface (not used for the centre's normal).
  double max_relative_depth_jump = 0.05;
  /// Standard deviation of the starting pose per axis (metres, radians), e.g. the measured loop
  /// closure's noise: the result is the maximum a posteriori pose given the start and the pairs.
  /// 0 = no prior (plain ICP; weakly held directions are only damped).
  double prior_translation_sigma = 0;
  double prior_rotation_sigma = 0;
  /// The pairs' residual variance is their mean square times this: neighbouring samples share
  /// their normal windows and the scene's systematic errors, so N pairs hold far fewer than N
  /// independent measurements. On the 251 true closures of the synthetic default (3 mm, 0.2
  /// degrees per axis) 10, 30 and 100 refined them to 3.3, 3.5 and 3.8 mm rms and 0.093, 0.103 and
  /// 0.128 degrees (from 5.2 mm, 0.34 degrees); plain ICP gave 6.7 mm, 0.21 degrees, some
  /// closures sliding 15 mm along walls.
  double residual_correlation = 30.0;
  /// The iteration stops when an update moves less than this (metres, and radians). Noisy depth
  /// re-pairs a few samples every iteration, so the updates do not fall to rounding: at 1e-5 a
  /// quarter of the synthetic closures did not stop within 30 iterations, at 1e-4 all did, with
  /// the same accuracy.
  double convergence = 1e-4;
};

struct IcpResult {
  Pose T_target_source = Pose::Identity();
  bool converged = false;  ///< the last update was below `convergence`
  int iterations = 0;
  std::size_t samples = 0;          ///< source samples with a depth and a normal
  std::size_t correspondences = 0;  ///< of those, paired at the last iteration
  /// correspondences / samples: the share of the source the target sees.
  double overlap = 0;
  double rms = 0;  ///< point-to-plane residual at the last iteration, metres
  /// Share of the source's samples that the result puts in front of the target's surface by more
  /// than the final gate, where the target's camera saw through them to something further away:
  /// the two frames contradict each other there. A few per cent at most where they see one scene
  /// (noise, occlusion edges); the furniture that one of two look-alike rooms has and the other
  /// lacks, where the registration has placed them on top of each other.
  double free_space_violation = 0;
  /// How well the paired surfaces hold all six directions of motion: the smallest eigenvalue of
  /// the point-to-plane normal matrix per pair, rotations scaled by the mean depth (the largest is
  /// at most 1). 0.006 for the room corner with a box and a sphere of the tests; 0 to rounding for
  /// one plane, whose sliding directions keep their starting values.
  double conditioning = 0;
  /// What the pairs measured of the pose: the Gauss-Newton Hessian of the last iteration's
  /// Tukey-weighted point-to-plane residuals divided by their variance (mean square residual x
  /// `residual_correlation`), so a closure is weighed by its own registration. Tangent at the
  /// result, perturbed on the right (T exp(delta), delta in the source camera's frame), ordered
  /// (translation in metres, rotation vector in radians) as a pose graph's edges are. A direction
  /// the surfaces do not hold (sliding along one plane) has no information. Zero if fewer than six
  /// pairs were found. The prior, if any, is not in it: it is what the start already knew.
  Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Zero();
  /// `information` plus the prior's, in the same tangent and order: what the result knows of the
  /// pose, the start's knowledge included. It is the information of the measurement the result
  /// replaces: along a direction the surfaces do not hold it is the prior's, not zero. Equal to
  /// `information` without a prior.
  Eigen::Matrix<double, 6, 6> posterior_information = Eigen::Matrix<double, 6, 6>::Zero();
};

/// A depth image (metres, 0 = no measurement) and the camera that took it.
struct DepthView {
  const DepthImage& depth;
  const PinholeCamera& camera;
};

/// A depth frame and its camera as the registration works on them: averaged down 2x2 until it is
/// no wider than IcpOptions::max_width, as refine_relative_pose does with a wider frame. A frame
/// registered against many others is reduced once and held at that size.
struct DepthFrame {
  DepthImage depth;
  PinholeCamera camera;
};
DepthFrame reduced_for_registration(DepthImage depth, PinholeCamera camera,
                                    const IcpOptions& options = {});

/// Refines T_target_source (the source camera in the target camera's frame) so that the source
/// frame's points lie on the target frame's surface. Deterministic (one thread; callers register
/// many pairs in parallel). Throws std::invalid_argument for an image of another size than its
/// camera.
IcpResult refine_relative_pose(const DepthView& target, const DepthView& source,
                               const Pose& T_target_source, const IcpOptions& options = {});

}  // namespace mm::registration
