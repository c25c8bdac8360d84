#pragma once
// RGB-D odometry of one robot (docs/odometry.md): each frame is aligned to the robot's current
// keyframe by dense Gauss-Newton on a point-to-plane term (projective association, as
// KinectFusion) and a photometric term (intensity differences, as DVO), coarse to fine over an
// image pyramid, with Tukey weights at each term's own robust scale. Tracking failures (no depth,
// too few inliers, a residual far above the segment's own, an impossible jump) are detected from
// what the alignment measures; the trajectory then goes on in a new segment, with no odometry
// edge across the break. Parallel over the TBB pool; the result does not depend on the thread
// count.

#include <cstddef>
#include <memory>
#include <optional>
#include <vector>

#include "multimesh/data/camera.h"
#include "multimesh/data/dataset.h"
#include "multimesh/data/frame.h"
#include "multimesh/data/odometry_stats.h"
#include "multimesh/data/trajectory.h"
#include "multimesh/odometry/surface_model.h"

namespace mm::odometry {

struct OdometryOptions {
  /// Frames wider than this are averaged down 2x2 until they are not: the pyramid's finest level.
  /// A 640 x 480 Kinect frame is tracked at 320 x 240, where 30 frames/s fit in 2 cores.
  int max_width = 320;
  /// Gauss-Newton steps per pyramid level, coarsest level first (each level halves the finer).
  std::vector<int> iterations = {10, 8, 5};
  /// A level stops when its update moves less than this (metres, and radians times 1 m).
  double convergence = 1e-5;
  /// ... or, above 0, when its step's chi-square xi' H xi in the information it was solved with
  /// is below this (the step within that many variances of the estimate, every pixel taken as
  /// independent). Noisy depth re-pairs pixels and the robust scales follow the residuals at
  /// every step, so the steps stall at a chi-square of about 2 instead of falling to
  /// `convergence`: on the synthetic room 4.6 of the finest level's 5 steps were taken. Where
  /// this stops a level, its last linearisation also gives the frame's quality (within that noise
  /// of the final pose; measured at the pose while the colour test runs), and a rotation-only
  /// step below it ends the rotation-only steps. Off by default: each early stop leaves the frame
  /// biased towards its guess, and the biases add up along the path. At 30 (registration/icp.h's
  /// allowance for neighbouring residuals that share their errors) the steps fell to a third and
  /// the tracking time to about half, but the far synthetic scene's ATE doubled; at 1 the time
  /// fell by about a tenth and the room test with unregistered colour ended 5.1 cm off instead of
  /// 3.2 (docs/odometry.md).
  double step_noise_chi2 = 0.0;
  double min_depth = 0.1;  ///< metres; other depths are not used
  double max_depth = 4.0;
  /// A frame point pairs with the keyframe pixel it projects to if they are closer than this and
  /// their normals within max_normal_angle_deg (KinectFusion's association: 10 cm, 20-30 deg).
  double max_pair_distance = 0.1;
  double max_normal_angle_deg = 30.0;
  /// Depth noise grows as depth^this: 2 for structured light and stereo (Kinect v1, RealSense:
  /// the disparity noise is a fixed fraction of a pixel, Khoshelham and Elberink 2012), about 1
  /// for time of flight, 0 for noise independent of depth. Point-to-plane residuals are divided
  /// by it, so a far pair weighs as much as its noise allows.
  double depth_noise_exponent = 2.0;
  /// Weights are Tukey's biweight at this many robust scales (1.4826 x the median absolute
  /// residual) of each term's residuals: 95 % efficiency at Gaussian noise.
  double tukey_scales = 4.685;
  /// The photometric term (intensity from colour; ignored for frames with no colour or colour of
  /// another size than depth). Each term is divided by its own robust variance, so a term whose
  /// residuals are large (unregistered colour, changing exposure) weighs itself down.
  bool photometric = true;
  double photometric_weight = 1.0;  ///< an extra factor on the photometric term
  /// The photometric term acts only on the motions the point-to-plane term leaves unobserved:
  /// the eigenvectors of its information (translations in m, turns times the mean depth) with an
  /// eigenvalue below this share of the largest. Colour not registered to depth (raw Kinect v1,
  /// 7-Scenes) biases the turns it measures; a flat wall slid along, the case colour is needed
  /// for, has three eigenvalues below 1e-6 of the largest, and the 7-Scenes scenes none below
  /// 1e-3 (measured; docs/odometry.md).
  double degenerate_conditioning = 1e-4;
  /// Use the photometric term in every direction (the default): the dataset format gives colour
  /// and depth one camera, that is colour registered to depth, and there colour holds the turns
  /// too (synthetic room, robot a: ATE 1.9 mm against 12.6 mm with colour only in the degenerate
  /// directions). false for colour that is not registered to depth (raw Kinect v1, 7-Scenes:
  /// RPE 1 s 2.54 cm / 0.85 deg against 2.87 cm / 1.32 deg in every direction).
  bool photometric_in_all_directions = true;
  /// With colour in every direction: test that the colour agrees with the depth. Over the first
  /// `colour_test_frames` tracked frames each alignment also measures how far the colour held
  /// the pose from the geometry's optimum: the chi-square, in the point-to-plane information, of
  /// the step that term alone would take from the final pose. If the median is above
  /// `colour_test_chi2`, the colour is taken as not registered and used only where the geometry
  /// is blind from then on. Over the first 30 frames (1 s at 30 Hz; a camera at rest shows no
  /// disagreement, so the test needs motion) the median was 8-15 on the synthetic default's
  /// robots (registered) and 3134 on 7-Scenes (a colour camera of 525 px beside the 585 px depth
  /// camera; docs/odometry.md). Those 30 frames are tracked with colour in every direction, as
  /// the format's one camera says it is.
  bool test_colour_registration = true;
  int colour_test_frames = 30;
  /// 6 degrees of freedom times 30, the allowance registration/icp.h makes for neighbouring
  /// residuals that share their errors: a decade and more from either measured median.
  double colour_test_chi2 = 180.0;
  /// A frame becomes the keyframe when fewer than this share of its points pair with the current
  /// keyframe: the keyframe no longer sees most of what the camera sees.
  double keyframe_min_overlap = 0.8;
  /// ... or when the camera is this far from the keyframe (metres, degrees): projective pairing
  /// and the keyframe's one view of each surface lose accuracy at wider baselines.
  double keyframe_max_distance = 0.3;
  double keyframe_max_angle_deg = 15.0;
  /// Failure: a frame with fewer valid points than this share of its pixels cannot be tracked.
  double min_valid_fraction = 0.05;
  /// Failure: fewer than this share of the frame's points pair with the keyframe (a keyframe is
  /// replaced at keyframe_min_overlap, so a fall this far is a lost track, not motion), or fewer
  /// than this share of the keyframe's (a frame that sees a sliver of the view, the rest hidden
  /// by something nearer than the sensor's range).
  double min_inlier_fraction = 0.3;
  /// Failure: the point-to-plane rms is above this many times the median of the segment's last
  /// `residual_history` tracked frames (and above residual_floor_m, Kinect v1's depth step at 1 m).
  double residual_factor = 4.0;
  int residual_history = 30;
  double residual_floor_m = 0.003;
  /// Failure: faster than a hand-held or robot camera moves (m/s, deg/s); a wrong convergence
  /// shows as such a jump.
  double max_speed = 3.0;
  double max_angular_speed_deg = 360.0;
  /// A break (frames with no usable depth, or whose alignment failed) is bridged if a frame
  /// within this many seconds of the last tracked one aligns to the keyframe before the break from
  /// a constant-velocity guess, and passes the failure tests; the trajectory then goes on in the
  /// same segment. 0.5 s: a few frames of a camera passing close to furniture, not a camera lost
  /// for good (a guess that far at 1 m/s is half a metre off, beyond the keyframe's pairing).
  double bridge_max_gap_s = 0.5;

  /// Throws InputError naming the first option out of range.
  void check() const;
};

/// A robot's odometry: the camera poses in the robot's own frame (first pose identity) of the
/// frames in the trajectory, and each frame's tracking quality and the segments.
struct OdometryResult {
  Trajectory trajectory;
  RobotOdometryStats stats;
};

/// Tracks frames one at a time (for a recording in memory, or a live camera).
class FrameTracker {
 public:
  /// With a `model`, every tracked frame is fused into it and each new keyframe is the model's
  /// depth from the keyframe's pose (frame to model); without, frame to keyframe.
  FrameTracker(const PinholeCamera& camera, const OdometryOptions& options,
               std::shared_ptr<SurfaceModel> model = nullptr);
  ~FrameTracker();
  FrameTracker(const FrameTracker&) = delete;
  FrameTracker& operator=(const FrameTracker&) = delete;

  /// Tracks the next frame (its pose field is ignored) and returns its quality. `T_prior` is the
  /// frame's pose in a prior odometry (a dataset's own, being refined), if it has one: its motion
  /// since the last frame placed is the alignment's initial guess instead of the constant
  /// velocity, and a frame that cannot be tracked is placed by that motion (from_prior) instead
  /// of opening a break left to loop closures. The trajectory then starts at the prior's first
  /// pose, in the prior's frame. Throws InputError naming the frame if its depth image is not of
  /// the camera's size.
  FrameTrackingQuality track(const Frame& frame, const std::optional<Pose>& T_prior = {});
  /// Everything tracked so far; segments and failure counts are complete.
  OdometryResult result() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

/// Reads the robot's recording (depth and colour; its ground truth is not used) and tracks every
/// frame, with progress on stderr. With a `prior` (the dataset's odometry, read by the caller),
/// each frame's pose there, where it has one, is passed to FrameTracker::track: the odometry is
/// the prior refined by the images. A frame whose image cannot be read is left out with a warning
/// naming it (unreadable_frames), as fusion leaves it out; a recording that cannot be listed
/// throws InputError naming the file.
OdometryResult track_sequence(const RobotRecording& robot, const OdometryOptions& options,
                              std::shared_ptr<SurfaceModel> model = nullptr,
                              const Trajectory* prior = nullptr);

}  // namespace mm::odometry
