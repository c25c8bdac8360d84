// Frame-to-keyframe tracking with segments: each frame is aligned to the current keyframe from a
// constant-velocity guess; a frame the keyframe no longer covers well becomes the next keyframe;
// a failed frame opens a break, which the next frame that aligns to the keyframe from the
// constant-velocity guess bridges, or, after bridge_max_gap_s, a new segment closes at the last
// trusted pose. Given a prior odometry (a dataset's own, being refined), its motion replaces the
// constant velocity as the guess, and a frame that cannot be tracked is placed by it instead of
// opening a break left to closures. With a surface model, every
// tracked frame is fused into it and each new keyframe's depth is the model's prediction from the
// keyframe's pose (KinectFusion's frame-to-model tracking, renewed at keyframes).

#include <algorithm>
#include <optional>
#include <string>
#include <vector>

#include "alignment.h"
#include "failure_detection.h"
#include "multimesh/data/error.h"
#include "multimesh/data/pose.h"
#include "multimesh/odometry/odometry.h"
#include "rgbd_pyramid.h"

namespace mm::odometry {
namespace {

// The frame interval assumed for the speed test when two stamps are equal or out of order.
constexpr double kDefaultFrameInterval = 1.0 / 30.0;

// A product of poses brought back onto SE(3). Eigen's Isometry3d inverts by transposing, which
// is exact only for a rotation: rounding that leaves a rotation slightly off SO(3) is then added,
// not cancelled, by every `A.inverse() * B`, and the guess (keyframe^-1 x last pose x velocity)
// sums three such errors per frame, so they grow about 2.4 times a frame. Unprojected, the pose's
// "rotation" scaled points by 0.1 % after 30 frames and by 5 % after 38 on 7-Scenes, and every
// alignment failed from there on.
Pose rigid(const Pose& T) {
  Pose out = T;
  out.linear() = project_to_so3(T.linear());
  return out;
}

}  // namespace

namespace {

void copy_alignment(const AlignmentResult& a, FrameTrackingQuality& q) {
  q.samples = a.samples;
  q.inliers = a.inliers;
  q.inlier_fraction = a.samples ? double(a.inliers) / double(a.samples) : 0.0;
  q.geometric_rms_m = a.geometric_rms_m;
  q.photometric_rms = a.photometric_rms;
  q.conditioning = a.conditioning;
  q.geometric_conditioning = a.geometric_conditioning;
  q.iterations = a.iterations;
}

}  // namespace

struct FrameTracker::State {
  State(const PinholeCamera& c, const OdometryOptions& o, std::shared_ptr<SurfaceModel> m)
      : camera(c), options(o), model(std::move(m)), history(o.residual_history) {}

  void start_segment(const FrameTrackingQuality& q);
  /// Where the frame being tracked should be: the last pose moved by the prior's motion since the
  /// last placed frame where both have a prior pose, else by the last velocity once per frame
  /// since the last tracked one.
  Pose predicted_pose() const;
  bool can_place_by_prior() const { return prior_now && prior_at_last; }
  /// Places a frame that could not be tracked at predicted_pose(), inside the open break. A frame
  /// with depth that ends a gap longer than bridge_max_gap_s becomes the keyframe there: the
  /// keyframe before the gap may no longer share the view.
  void place_by_prior(FrameTrackingQuality& q, RgbdPyramid* pyramid, double stamp);
  /// Opens a segment at this frame, the keyframe, at the last trusted pose (identity at first).
  void restart_at(FrameTrackingQuality& q, RgbdPyramid&& pyramid);
  void append(const FrameTrackingQuality& q, const Pose& pose);
  /// A frame whose depth repeats the previous frame's (`previous_depth`), while tracking goes on
  /// (inside a break the last pose is not the previous frame's).
  bool repeats_previous(const Frame& frame) const {
    return tracking && !open_break && frame.depth.data == previous_depth.data;
  }
  /// Holds a repeated frame at the last pose. Velocity and stamp stay those of the last frame
  /// tracked, so the next frame is guessed and speed-tested across the real interval.
  void hold(const FrameTrackingQuality& q);
  /// A frame with depth that ends a gap of more than bridge_max_gap_s since the last tracked one.
  bool gap_is_long(double stamp) const {
    return stamp - last_tracked_stamp > options.bridge_max_gap_s;
  }
  bool keyframe_is_stale(const AlignmentResult& a, const Pose& T_world_camera) const;
  /// A frame that could not be tracked while tracking went on: it opens a break, or adds to the
  /// open one.
  void miss(const FrameTrackingQuality& q);
  /// Closes the open break, bridged or not.
  void close_break(bool bridged);
  /// Aligns the frame to the keyframe from the constant-velocity guess and, if it passes the
  /// failure tests, appends it (and makes it the keyframe if the old one no longer covers it).
  /// False, with q.failure set, if it does not.
  bool track_against_keyframe(const Frame& frame, RgbdPyramid& pyramid, FrameTrackingQuality& q);
  /// The colour test (OdometryOptions::test_colour_registration) is still collecting frames.
  bool colour_test_open() const {
    return options.photometric && options.photometric_in_all_directions &&
           options.test_colour_registration && !colour_tested;
  }
  /// Adds a tracked frame's colour pull to the test and decides when it has enough.
  void test_colour(const AlignmentResult& a);
  /// The frame as the next keyframe: with a model, the depth the model predicts from its pose.
  RgbdPyramid as_keyframe(RgbdPyramid&& pyramid, const Pose& T_world_camera) const;

  PinholeCamera camera;
  OdometryOptions options;
  std::shared_ptr<SurfaceModel> model;  ///< may be null: frame-to-keyframe alone
  ResidualHistory history;
  RgbdPyramid keyframe;
  Pose T_world_keyframe = Pose::Identity();
  Pose last_pose = Pose::Identity();
  Pose velocity = Pose::Identity();  ///< last frame-to-frame motion, T_previous_current
  double last_stamp = 0;
  double last_tracked_stamp = 0;      ///< of the last frame aligned (or starting a segment)
  std::optional<Pose> prior_now;      ///< the prior's pose of the frame being tracked
  std::optional<Pose> prior_at_last;  ///< ... and of the last frame placed
  bool tracking = false;              ///< a segment is open and has a keyframe
  std::vector<double> colour_pulls;   ///< the colour test's chi-squares so far
  bool colour_tested = false;
  bool colour_seen = false;   ///< a frame had colour the photometric term could use
  DepthImage previous_depth;  ///< the last frame's depth as read
  /// An open break: frames since the last tracked one could not be tracked.
  std::optional<TrackingBreak> open_break;
  std::size_t frames_since_tracked = 0;  ///< frames read since the last one appended
  OdometryResult result;
};

void FrameTracker::State::miss(const FrameTrackingQuality& q) {
  if (!open_break) {
    open_break = TrackingBreak{q.frame_index, q.timestamp, 0, false, "none"};
  }
  ++open_break->frames_missing;
}

void FrameTracker::State::close_break(bool bridged) {
  open_break->bridged = bridged;
  if (open_break->how != "odometry_prior") open_break->how = bridged ? "constant_velocity" : "none";
  result.stats.breaks.push_back(*open_break);
  open_break.reset();
}

bool FrameTracker::State::track_against_keyframe(const Frame& frame, RgbdPyramid& pyramid,
                                                 FrameTrackingQuality& q) {
  const Pose guess = rigid(T_world_keyframe.inverse() * predicted_pose());
  // While the colour is tested, each alignment also measures how far the colour held the pose
  // from the geometry's optimum.
  const bool testing_colour = colour_test_open();
  const AlignmentResult a = align_frames(keyframe, pyramid, guess, options, testing_colour);
  copy_alignment(a, q);
  const Pose pose = rigid(T_world_keyframe * a.T_reference_current);
  const Pose motion = rigid(last_pose.inverse() * pose);
  const double dt =
      frame.timestamp > last_stamp ? frame.timestamp - last_stamp : kDefaultFrameInterval;
  q.failure = detect_failure(a, motion, dt, keyframe.valid_points, history, options);
  if (q.failure != TrackingFailure::kNone) return false;
  // Across a break the motion spans several frames: the velocity stays the last frame's.
  if (frames_since_tracked == 0) velocity = motion;
  history.add(a.geometric_rms_m);
  if (testing_colour) test_colour(a);
  if (model) model->integrate(pyramid.levels[0].depth, pyramid.levels[0].camera, pose);
  if (keyframe_is_stale(a, pose)) {
    q.keyframe = true;
    keyframe = as_keyframe(std::move(pyramid), pose);
    T_world_keyframe = pose;
  }
  append(q, pose);
  last_tracked_stamp = q.timestamp;
  return true;
}

Pose FrameTracker::State::predicted_pose() const {
  if (can_place_by_prior()) return rigid(last_pose * (prior_at_last->inverse() * *prior_now));
  // The last motion once for each frame since the last tracked one (more than one across a
  // break).
  Pose predicted = last_pose;
  for (std::size_t k = 0; k <= frames_since_tracked; ++k) predicted = predicted * velocity;
  return predicted;
}

void FrameTracker::State::place_by_prior(FrameTrackingQuality& q, RgbdPyramid* pyramid,
                                         double stamp) {
  const Pose pose = predicted_pose();
  const bool rekey = pyramid != nullptr && gap_is_long(stamp);
  miss(q);
  open_break->bridged = true;
  open_break->how = "odometry_prior";
  q.from_prior = true;
  q.in_trajectory = true;
  if (rekey) {
    q.keyframe = true;
    if (model) {
      model->clear();
      model->integrate(pyramid->levels[0].depth, pyramid->levels[0].camera, pose);
    }
    keyframe = std::move(*pyramid);
    T_world_keyframe = pose;
    velocity = Pose::Identity();
    history.clear();
    last_tracked_stamp = stamp;
  }
  append(q, pose);
}

void FrameTracker::State::start_segment(const FrameTrackingQuality& q) {
  OdometrySegment segment;
  segment.first_frame = q.frame_index;
  segment.first_stamp = q.timestamp;
  result.stats.segments.push_back(segment);
  velocity = Pose::Identity();
  history.clear();
  tracking = true;
  last_tracked_stamp = q.timestamp;
}

void FrameTracker::State::restart_at(FrameTrackingQuality& q, RgbdPyramid&& pyramid) {
  // The first segment starts where the prior has the camera, so that the trajectory shares the
  // prior's frame.
  if (result.stats.segments.empty() && prior_now) last_pose = *prior_now;
  start_segment(q);
  q.keyframe = true;
  if (model) {
    model->clear();
    model->integrate(pyramid.levels[0].depth, pyramid.levels[0].camera, last_pose);
  }
  keyframe = std::move(pyramid);
  T_world_keyframe = last_pose;
  append(q, last_pose);
}

void FrameTracker::State::append(const FrameTrackingQuality& q, const Pose& pose) {
  OdometrySegment& segment = result.stats.segments.back();
  segment.last_frame = q.frame_index;
  segment.last_stamp = q.timestamp;
  ++segment.frames;
  result.trajectory.poses().push_back({q.timestamp, pose});
  last_pose = pose;
  last_stamp = q.timestamp;
  prior_at_last = prior_now;
  frames_since_tracked = 0;
}

void FrameTracker::State::hold(const FrameTrackingQuality& q) {
  const double stamp = last_stamp;
  const std::optional<Pose> prior = prior_at_last;
  append(q, last_pose);
  last_stamp = stamp;
  prior_at_last = prior;
  ++result.stats.repeated_frames;
}

bool FrameTracker::State::keyframe_is_stale(const AlignmentResult& a,
                                            const Pose& T_world_camera) const {
  // Overlap is what association pairs, not what the robust weights keep: a reference of less
  // noise (a model's prediction) narrows the weights' cut-off without covering less.
  const double overlap = a.samples ? double(a.pairs) / double(a.samples) : 0.0;
  const Pose from_keyframe = T_world_keyframe.inverse() * T_world_camera;
  const double angle_deg = Eigen::AngleAxisd(from_keyframe.linear()).angle() * 180.0 / M_PI;
  return overlap < options.keyframe_min_overlap ||
         from_keyframe.translation().norm() > options.keyframe_max_distance ||
         angle_deg > options.keyframe_max_angle_deg;
}

RgbdPyramid FrameTracker::State::as_keyframe(RgbdPyramid&& pyramid,
                                             const Pose& T_world_camera) const {
  if (!model) return std::move(pyramid);
  PyramidLevel finest = std::move(pyramid.levels[0]);
  const DepthImage predicted =
      model->predict_depth(finest.camera, T_world_camera, finest.depth, options.max_pair_distance);
  // Where the model has no surface (first seen in this frame, or outside its band) the frame's
  // own depth stands in.
  for (std::size_t i = 0; i < finest.depth.data.size(); ++i) {
    if (predicted.data[i] > 0) finest.depth.data[i] = predicted.data[i];
  }
  return pyramid_from(std::move(finest), int(pyramid.levels.size()));
}

void FrameTracker::State::test_colour(const AlignmentResult& a) {
  if (a.colour_pull <= 0) return;  // no colour paired in this frame
  colour_pulls.push_back(a.colour_pull);
  if (int(colour_pulls.size()) < options.colour_test_frames) return;
  colour_tested = true;
  std::vector<double> sorted = colour_pulls;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  result.stats.colour_pull_median = sorted[sorted.size() / 2];
  if (result.stats.colour_pull_median > options.colour_test_chi2) {
    options.photometric_in_all_directions = false;
  }
}

FrameTracker::FrameTracker(const PinholeCamera& camera, const OdometryOptions& options,
                           std::shared_ptr<SurfaceModel> model)
    : state_(std::make_unique<State>(camera, options, std::move(model))) {
  options.check();
  if (!camera.valid()) throw InputError("odometry: the camera has no valid intrinsics");
}

FrameTracker::~FrameTracker() = default;

FrameTrackingQuality FrameTracker::track(const Frame& frame, const std::optional<Pose>& T_prior) {
  State& s = *state_;
  s.prior_now = T_prior;
  if (frame.depth.width != s.camera.width || frame.depth.height != s.camera.height) {
    throw InputError(frame.depth_path, "frame " + std::to_string(frame.index) +
                                           ": depth image is not of the camera's size");
  }
  FrameTrackingQuality q;
  q.frame_index = frame.index;
  q.timestamp = frame.timestamp;
  ++s.result.stats.frames;
  if (s.repeats_previous(frame)) {
    // Aligning it again would measure no motion and take the velocity with it.
    q.repeated = true;
    s.hold(q);
    q.segment = s.result.stats.segments.size() - 1;
    s.result.stats.frame_quality.push_back(q);
    return q;
  }
  s.previous_depth = frame.depth;
  RgbdPyramid pyramid = build_pyramid(frame, s.camera, s.options, int(s.options.iterations.size()));
  s.colour_seen |= pyramid.has_intensity();
  const std::size_t pixels = pyramid.levels[0].points.size();
  const bool has_depth =
      double(pyramid.valid_points) >= s.options.min_valid_fraction * double(pixels);
  if (!s.tracking) {
    // Nothing tracked yet: the first frame with depth starts the first segment.
    if (has_depth) {
      s.restart_at(q, std::move(pyramid));
    } else {
      q.failure = TrackingFailure::kNoDepth;
      q.in_trajectory = false;
    }
  } else if (!has_depth) {
    q.failure = TrackingFailure::kNoDepth;
  } else {
    s.track_against_keyframe(frame, pyramid, q);
  }
  if (s.tracking && q.failure != TrackingFailure::kNone && !q.keyframe && s.can_place_by_prior()) {
    s.place_by_prior(q, has_depth ? &pyramid : nullptr, frame.timestamp);
  } else if (s.tracking && q.failure != TrackingFailure::kNone && !q.keyframe) {
    q.in_trajectory = false;
    if (has_depth && s.gap_is_long(frame.timestamp)) {
      // Too long to bridge: a new segment starts here, at the last trusted pose, with no
      // odometry edge across the break.
      if (!s.open_break) s.miss(q);
      s.close_break(false);
      q.in_trajectory = true;
      s.restart_at(q, std::move(pyramid));
    } else {
      s.miss(q);
      ++s.frames_since_tracked;
    }
  } else if (s.open_break && q.in_trajectory && !q.from_prior) {
    s.close_break(true);
  }
  if (q.in_trajectory) q.segment = s.result.stats.segments.size() - 1;
  if (q.failure != TrackingFailure::kNone) ++s.result.stats.failures;
  s.result.stats.frame_quality.push_back(q);
  return q;
}

OdometryResult FrameTracker::result() const {
  const State& s = *state_;
  OdometryResult r = s.result;
  // A break still open ends the recording: no frame bridged it.
  if (s.open_break) r.stats.breaks.push_back(*s.open_break);
  if (!s.colour_seen) {
    r.stats.colour_use = "none";
  } else {
    const bool all = s.options.photometric_in_all_directions && !s.colour_test_open();
    r.stats.colour_use = all ? "all_directions" : "degenerate_directions";
  }
  return r;
}

}  // namespace mm::odometry
