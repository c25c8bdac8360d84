// RGB-D odometry on sequences ray-cast at test time: the synthetic room along a robot's path (with
// Kinect-like depth noise), a flat textured wall passed sideways (the degenerate case the
// photometric term is for), and broken frames (blank, all out of range) in a sequence.

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <vector>

#include "multimesh/data/error.h"
#include "multimesh/odometry/odometry.h"
#include "multimesh/pipeline/tracking_model.h"
#include "multimesh/render/ray_caster.h"
#include "multimesh/synth/scene.h"
#include "multimesh/synth/synthetic_dataset.h"

namespace mm {
namespace {

using odometry::FrameTracker;
using odometry::OdometryOptions;
using odometry::OdometryResult;

const PinholeCamera kCamera{320, 240, 262.5, 262.5, 159.5, 119.5, 5000.0};

struct Sequence {
  std::vector<Frame> frames;
  std::vector<Pose> truth;  ///< T_world_camera of each frame
};

Sequence render_sequence(const TriangleMesh& mesh, const std::vector<Pose>& poses, bool noise) {
  const render::RayCaster caster(mesh);
  Sequence s;
  for (std::size_t k = 0; k < poses.size(); ++k) {
    const render::RenderedView view = caster.render(kCamera, poses[k]);
    Frame f;
    f.index = k;
    f.timestamp = 1000.0 + k / 30.0;
    f.depth_path = "rendered/" + std::to_string(k) + ".png";
    f.depth = noise ? synth::add_depth_noise(view.depth, view.normal, kCamera,
                                             synth::DepthNoiseModel{}, 17 + k)
                    : view.depth;
    f.color = view.color;
    s.frames.push_back(std::move(f));
    s.truth.push_back(poses[k]);
  }
  return s;
}

OdometryResult track(const std::vector<Frame>& frames, const OdometryOptions& options = {}) {
  FrameTracker tracker(kCamera, options);
  for (const Frame& f : frames) tracker.track(f);
  return tracker.result();
}

/// The tracked pose of the last frame against the truth, both relative to the first frame.
Pose final_error(const OdometryResult& r, const Sequence& s) {
  const Pose truth = s.truth.front().inverse() * s.truth.back();
  return truth.inverse() * r.trajectory.poses().back().pose;
}

double degrees(const Pose& T) { return Eigen::AngleAxisd(T.linear()).angle() * 180.0 / M_PI; }

Sequence room_sequence(std::size_t frames) {
  const synth::SceneOptions scene;
  const TriangleMesh mesh = synth::make_indoor_scene(scene, 1);
  const Trajectory path = synth::robot_trajectory(0, 1, 300, 30.0, 1000.0, scene);
  std::vector<Pose> poses;
  for (std::size_t k = 0; k < frames; ++k) poses.push_back(path.poses()[k].pose);
  return render_sequence(mesh, poses, true);
}

TEST(Odometry, RecoversTheMotionThroughTheSyntheticRoomWithNoisyDepth) {
  const Sequence s = room_sequence(30);
  const OdometryResult r = track(s.frames);
  ASSERT_EQ(r.trajectory.size(), s.frames.size());
  EXPECT_EQ(r.stats.failures, 0u);
  EXPECT_EQ(r.stats.segments.size(), 1u);
  // The first pose is the identity: the trajectory is in the robot's own frame.
  EXPECT_LT(r.trajectory.poses().front().pose.translation().norm(), 1e-12);
  const double path_m = (s.truth.back().translation() - s.truth.front().translation()).norm();
  const Pose error = final_error(r, s);
  // 1 s and 73 cm along the path, turning 3.5 degrees a frame, with Kinect-like noise of up to
  // 1.4 cm per pixel on the far walls: measured 1.2 cm and 0.12 degrees at the end.
  EXPECT_GT(path_m, 0.5);
  EXPECT_LT(error.translation().norm(), 0.02);
  EXPECT_LT(degrees(error), 0.3);
  for (const FrameTrackingQuality& q : r.stats.frame_quality) {
    if (q.frame_index == 0) continue;
    EXPECT_GT(q.inlier_fraction, 0.6) << "frame " << q.frame_index;
    EXPECT_LT(q.geometric_rms_m, 0.01) << "frame " << q.frame_index;
    EXPECT_GT(q.conditioning, 0.0) << "frame " << q.frame_index;
  }
}

double distance_from_so3(const Pose& T) {
  return (T.linear().transpose() * T.linear() - Eigen::Matrix3d::Identity()).norm();
}

TEST(Odometry, PosesStayRigidOverManyChainedFrames) {
  // Frame poses are chained products (keyframe pose x alignment, keyframe^-1 x last x velocity).
  // Rounding that leaves a rotation off SO(3) grew 2.4 times a frame when Isometry3d's inverse
  // (a transpose) was applied to it: 1e-16 at the start, 1e-3 by frame 30, a failure at every
  // frame after 38 on 7-Scenes. Here two noisy views of one place, alternated for 60 frames.
  const synth::SceneOptions scene;
  const TriangleMesh mesh = synth::make_indoor_scene(scene, 1);
  const Trajectory path = synth::robot_trajectory(0, 1, 300, 30.0, 1000.0, scene);
  const Sequence still = render_sequence(mesh, {path.poses()[0].pose, path.poses()[0].pose}, true);
  FrameTracker tracker(kCamera, {});
  for (std::size_t k = 0; k < 60; ++k) {
    Frame f = still.frames[k % 2];
    f.index = k;
    f.timestamp = 1000.0 + k / 30.0;
    tracker.track(f);
  }
  const OdometryResult r = tracker.result();
  EXPECT_EQ(r.stats.failures, 0u);
  double worst = 0;
  for (const StampedPose& p : r.trajectory.poses())
    worst = std::max(worst, distance_from_so3(p.pose));
  EXPECT_LT(worst, 1e-12);
  // Two noisy views of one scene: the estimate stays at rest to well under a millimetre.
  EXPECT_LT(r.trajectory.poses().back().pose.translation().norm(), 1e-3);
}

/// The colour as a camera of 0.9 times the depth camera's focal length would see it (Kinect v1's
/// colour camera, 525 px, beside its depth camera, 585 px, unregistered as in 7-Scenes): colour
/// pixel u shows what depth pixel c + (u - c) / 0.9 sees, nearest neighbour.
void unregister_colour(Frame& f) {
  const ColorImage original = *f.color;
  const double s = 525.0 / 585.0;
  for (int v = 0; v < original.height; ++v) {
    for (int u = 0; u < original.width; ++u) {
      const int su = int(std::lround(kCamera.cx + (u - kCamera.cx) / s));
      const int sv = int(std::lround(kCamera.cy + (v - kCamera.cy) / s));
      const bool inside = su >= 0 && sv >= 0 && su < original.width && sv < original.height;
      for (int c = 0; c < 3; ++c) f.color->at(u, v, c) = inside ? original.at(su, sv, c) : 0;
    }
  }
}

TEST(Odometry, ColourNotRegisteredToDepthDoesNotBiasTheTurns) {
  Sequence s = room_sequence(30);
  for (Frame& f : s.frames) unregister_colour(f);
  OdometryOptions unregistered;
  unregistered.photometric_in_all_directions = false;
  const OdometryResult r = track(s.frames, unregistered);
  EXPECT_EQ(r.stats.failures, 0u);
  // The colour acts only where the room's geometry is degenerate (at the coarse levels): measured
  // 3.2 cm and 0.05 degrees after 73 cm (with registered colour 0.9 cm; geometry alone falls into
  // a false minimum, 33 cm and 4.8 degrees).
  const Pose error = final_error(r, s);
  EXPECT_LT(error.translation().norm(), 0.05);
  EXPECT_LT(degrees(error), 0.3);
  // The same colour in every direction, untested: measured 16 cm and 3.6 degrees (and 1 mm,
  // 0.001 degrees with registered colour, the case it is for).
  OdometryOptions untested;
  untested.test_colour_registration = false;
  const Pose biased = final_error(track(s.frames, untested), s);
  EXPECT_GT(biased.translation().norm(), 0.1);
  EXPECT_GT(degrees(biased), 2.0);
}

/// The pose of frame `last` relative to frame `first`, tracked against the truth (frames by
/// their stamps: a failed frame is not in the trajectory).
Pose relative_error(const OdometryResult& r, const Sequence& s, std::size_t first,
                    std::size_t last) {
  const Pose truth = s.truth[first].inverse() * s.truth[last];
  const Pose tracked = r.trajectory.at(s.frames[first].timestamp)->inverse() *
                       *r.trajectory.at(s.frames[last].timestamp);
  return truth.inverse() * tracked;
}

TEST(Odometry, ColourIsTestedAgainstTheDepthAndUsedOnlyWhereItAgrees) {
  // 60 frames (2 s) of the room. The test decides after the first 30 tracked frames from the
  // median chi-square of the colour's pull on the pose, in the point-to-plane information.
  Sequence s = room_sequence(60);
  const OdometryResult registered = track(s.frames);
  // Registered colour: a pull of a few times the 6 degrees of freedom (measured median 31.9),
  // colour kept in every direction; 0.5 mm and 0.009 degrees off at the end.
  EXPECT_EQ(registered.stats.colour_use, "all_directions");
  EXPECT_GT(registered.stats.colour_pull_median, 0.0);
  EXPECT_LT(registered.stats.colour_pull_median, 90.0);
  EXPECT_LT(final_error(registered, s).translation().norm(), 0.005);
  // The same frames with colour as the 525 px camera beside the depth camera sees them: a pull
  // of hundreds (measured median 434; 3134 on 7-Scenes), and colour only where the geometry is
  // blind from the decision on (measured 0.8 mm and 0.015 degrees from frame 31 to 59).
  for (Frame& f : s.frames) unregister_colour(f);
  const OdometryResult found = track(s.frames);
  EXPECT_EQ(found.stats.colour_use, "degenerate_directions");
  EXPECT_GT(found.stats.colour_pull_median, OdometryOptions{}.colour_test_chi2);
  // Before the decision, colour in every direction turned a few of the first frames into jumps
  // (reported failures, each bridged by the next frame); none after it.
  for (const FrameTrackingQuality& q : found.stats.frame_quality) {
    if (q.failure != TrackingFailure::kNone) EXPECT_LE(q.frame_index, 30u);
  }
  const Pose after = relative_error(found, s, 31, 59);
  EXPECT_LT(after.translation().norm(), 0.01);
  EXPECT_LT(degrees(after), 0.1);
}

/// A 4 m x 3 m wall of 6 cm cells of random brightness at x = 0, seen from 1.2 m away (x = -1.2)
/// by a camera that slides 1 cm a frame along it (y): the depth is one plane, which holds only the
/// distance to the wall and two of the three turns.
Sequence wall_sequence(std::size_t frames) {
  TriangleMesh mesh;
  synth::add_box(mesh, {0.0, -2.0, -1.5}, {0.05, 2.0, 1.5}, {0.5, 0.5, 0.5}, 0.06, 3);
  std::vector<Pose> poses;
  for (std::size_t k = 0; k < frames; ++k) {
    Pose T = Pose::Identity();
    // Optical z along world +x (towards the wall), x along +y, y along +z: right-handed.
    T.linear() << 0, 0, 1, 1, 0, 0, 0, 1, 0;
    T.translation() = Eigen::Vector3d(-1.2, -0.15 + 0.01 * k, 0.0);
    poses.push_back(T);
  }
  return render_sequence(mesh, poses, false);
}

TEST(Odometry, DoesNotDriftAlongAFlatTexturedWallWithThePhotometricTerm) {
  const Sequence s = wall_sequence(30);
  const OdometryResult with_colour = track(s.frames);
  const Pose error = final_error(with_colour, s);
  EXPECT_EQ(with_colour.stats.failures, 0u);
  // 29 cm of sliding; the intensity edges of the cells hold it to a few millimetres.
  EXPECT_LT(error.translation().norm(), 0.005);
  EXPECT_LT(degrees(error), 0.2);
  // Geometry alone sees no sliding: the plane's point-to-plane information has three zero
  // eigenvalues, and the estimate stays behind by most of the true 29 cm.
  OdometryOptions geometry_only;
  geometry_only.photometric = false;
  const OdometryResult without = track(s.frames, geometry_only);
  EXPECT_GT(final_error(without, s).translation().norm(), 0.1);
  EXPECT_LT(without.stats.frame_quality.back().geometric_conditioning, 1e-6);
  EXPECT_GT(with_colour.stats.frame_quality.back().conditioning, 1e-6);
}

TEST(Odometry, AnExposureStepIsNotReadAsMotion) {
  // From frame 10 on the colour is recorded at half the light (an auto-exposure step). The
  // photometric term's Tukey weights at its own robust scale take the frames straddling the step
  // down, and the geometry carries them: the end is as close as without the step (measured
  // 1.3 mm and 0.006 degrees; 1.1 mm with an exposure ratio fitted per alignment, which was
  // tried and left out for so little).
  Sequence s = room_sequence(30);
  for (std::size_t k = 10; k < s.frames.size(); ++k) {
    for (std::uint8_t& c : s.frames[k].color->data) c = std::uint8_t(c / 2);
  }
  const OdometryResult r = track(s.frames);
  EXPECT_EQ(r.stats.failures, 0u);
  const Pose error = final_error(r, s);
  EXPECT_LT(error.translation().norm(), 0.005);
  EXPECT_LT(degrees(error), 0.2);
}

TEST(Odometry, ABlankAndAnOutOfRangeFrameAreReportedFailuresThatTheNextFrameBridges) {
  Sequence s = room_sequence(12);
  for (float& z : s.frames[4].depth.data) z = 0;      // no measurement at all
  for (float& z : s.frames[8].depth.data) z = 20.0f;  // all beyond max_depth
  const OdometryResult r = track(s.frames);
  ASSERT_EQ(r.stats.frame_quality.size(), 12u);
  for (std::size_t k : {4, 8}) {
    const FrameTrackingQuality& q = r.stats.frame_quality[k];
    EXPECT_EQ(q.failure, TrackingFailure::kNoDepth) << "frame " << k;
    EXPECT_FALSE(q.in_trajectory) << "frame " << k;
  }
  EXPECT_EQ(r.stats.failures, 2u);
  EXPECT_EQ(r.trajectory.size(), 10u);
  // The frame after each aligns to the keyframe from two frames of the last motion: one segment,
  // each break reported as bridged, and the end as accurate as without them (the room test's
  // 0.9 mm; measured 0.7 mm and 0.04 degrees).
  ASSERT_EQ(r.stats.segments.size(), 1u);
  ASSERT_EQ(r.stats.breaks.size(), 2u);
  for (std::size_t b = 0; b < 2; ++b) {
    EXPECT_EQ(r.stats.breaks[b].first_frame, b == 0 ? 4u : 8u);
    EXPECT_EQ(r.stats.breaks[b].frames_missing, 1u);
    EXPECT_TRUE(r.stats.breaks[b].bridged);
    EXPECT_EQ(r.stats.breaks[b].how, "constant_velocity");
  }
  const Pose error = final_error(r, s);
  EXPECT_LT(error.translation().norm(), 0.005);
  EXPECT_LT(degrees(error), 0.2);
}

TEST(Odometry, ADropoutLongerThanTheBridgeStartsANewSegment) {
  // 20 frames with no depth in the middle of 40 (0.67 s at 30 Hz, longer than the 0.5 s a
  // constant-velocity guess is trusted for): the first frame after them starts a new segment at
  // the last pose, and the break is reported as not bridged, for loop closures to join.
  Sequence s = room_sequence(40);
  for (std::size_t k = 10; k < 30; ++k) {
    for (float& z : s.frames[k].depth.data) z = 0;
  }
  OdometryOptions options;
  const OdometryResult r = track(s.frames, options);
  ASSERT_EQ(r.stats.segments.size(), 2u);
  EXPECT_EQ(r.stats.segments[0].last_frame, 9u);
  EXPECT_EQ(r.stats.segments[1].first_frame, 30u);
  ASSERT_EQ(r.stats.breaks.size(), 1u);
  EXPECT_EQ(r.stats.breaks[0].first_frame, 10u);
  EXPECT_EQ(r.stats.breaks[0].frames_missing, 20u);
  EXPECT_FALSE(r.stats.breaks[0].bridged);
  EXPECT_EQ(r.stats.breaks[0].how, "none");
  // Four frames of the same are bridged: the guess from five frames of the last motion is close
  // enough for the keyframe's pairing. (Eight were not: at the room path's 0.7 m/s and swaying
  // heading, the camera is then beyond what the keyframe covers, and the break is left to the
  // loop closures.)
  Sequence shorter = room_sequence(40);
  for (std::size_t k = 10; k < 14; ++k) {
    for (float& z : shorter.frames[k].depth.data) z = 0;
  }
  const OdometryResult bridged = track(shorter.frames, options);
  EXPECT_EQ(bridged.stats.segments.size(), 1u);
  ASSERT_EQ(bridged.stats.breaks.size(), 1u);
  EXPECT_TRUE(bridged.stats.breaks[0].bridged);
  EXPECT_EQ(bridged.stats.breaks[0].frames_missing, 4u);
}

TEST(Odometry, ARepeatedDepthFrameIsReportedAndHeldAtThePreviousPose) {
  // A recorder that drops a depth frame stores the last one again (7-Scenes: 91 of 1000), with
  // the colour of its own moment: frame 6 carries frame 5's depth, so its true pose is frame 5's.
  Sequence s = room_sequence(13);
  s.frames[6].depth = s.frames[5].depth;
  s.truth[6] = s.truth[5];
  const OdometryResult r = track(s.frames);
  ASSERT_EQ(r.trajectory.size(), 13u);
  EXPECT_EQ(r.stats.failures, 0u);
  EXPECT_EQ(r.stats.segments.size(), 1u);
  EXPECT_EQ(r.stats.repeated_frames, 1u);
  for (const FrameTrackingQuality& q : r.stats.frame_quality) {
    EXPECT_EQ(q.repeated, q.frame_index == 6) << "frame " << q.frame_index;
  }
  // Held exactly, not re-aligned.
  const Pose& held = r.trajectory.poses()[6].pose;
  EXPECT_EQ(held.matrix(), r.trajectory.poses()[5].pose.matrix());
  // The frame after it, two frames' motion on from the held pose, is tracked as in the room
  // test: measured 0.6 mm and 0.06 degrees at the end.
  const Pose error = final_error(r, s);
  EXPECT_LT(error.translation().norm(), 0.005);
  EXPECT_LT(degrees(error), 0.2);
}

TEST(Odometry, AJumpToAnotherPartOfTheRoomIsAReportedFailure) {
  const synth::SceneOptions scene;
  const TriangleMesh mesh = synth::make_indoor_scene(scene, 1);
  const Trajectory path = synth::robot_trajectory(0, 1, 300, 30.0, 1000.0, scene);
  // Six frames along the path, then a frame a third of the loop further on.
  std::vector<Pose> poses;
  for (std::size_t k = 0; k < 6; ++k) poses.push_back(path.poses()[k].pose);
  poses.push_back(path.poses()[100].pose);
  const Sequence s = render_sequence(mesh, poses, false);
  const OdometryResult r = track(s.frames);
  EXPECT_NE(r.stats.frame_quality.back().failure, TrackingFailure::kNone);
  EXPECT_EQ(r.stats.failures, 1u);
  // The jumped frame is left out; the recording ends inside the break, which stays unbridged.
  EXPECT_EQ(r.stats.segments.size(), 1u);
  EXPECT_EQ(r.trajectory.size(), 6u);
  ASSERT_EQ(r.stats.breaks.size(), 1u);
  EXPECT_EQ(r.stats.breaks[0].first_frame, 6u);
  EXPECT_FALSE(r.stats.breaks[0].bridged);
}

TEST(Odometry, AModelOfTheSegmentHoldsTheStartWhenThePathReturnsToIt) {
  // 16 frames along the room's path and back (31 frames), noisy depth. Against the keyframes
  // alone the return is measured from keyframes taken on the way; against the model (a TSDF of
  // every tracked frame, pipeline/tracking_model.h) the last keyframes are the model's surface
  // from their poses, which holds what the first frames saw.
  const synth::SceneOptions scene;
  const TriangleMesh mesh = synth::make_indoor_scene(scene, 1);
  const Trajectory path = synth::robot_trajectory(0, 1, 300, 30.0, 1000.0, scene);
  std::vector<Pose> poses;
  for (int k = 0; k <= 15; ++k) poses.push_back(path.poses()[std::size_t(k)].pose);
  // The camera stops at the turning point (a constant-velocity guess through a reversal of a
  // 3.5-degree-a-frame turn is 7 degrees off).
  for (int k = 0; k < 3; ++k) poses.push_back(poses.back());
  for (int k = 14; k >= 0; --k) poses.push_back(path.poses()[std::size_t(k)].pose);
  const Sequence s = render_sequence(mesh, poses, true);
  FrameTracker with_model(kCamera, {},
                          pipeline::make_tsdf_tracking_model(pipeline::TrackingModelOptions{}, {}));
  for (const Frame& f : s.frames) with_model.track(f);
  const OdometryResult model = with_model.result();
  const OdometryResult keyframes = track(s.frames);
  EXPECT_EQ(model.stats.failures, 0u);
  EXPECT_EQ(keyframes.stats.failures, 0u);
  const Pose model_error = final_error(model, s), keyframe_error = final_error(keyframes, s);
  // Back at the start after 0.5 m there and back: measured 1.8 mm and 0.019 degrees with the
  // model, 1.7 mm and 0.079 degrees against keyframes alone.
  EXPECT_LT(model_error.translation().norm(), 0.003);
  EXPECT_LT(degrees(model_error), 0.04);
  EXPECT_LT(degrees(model_error), 0.5 * degrees(keyframe_error));
}

std::size_t steps_taken(const OdometryResult& r) {
  std::size_t n = 0;
  for (const FrameTrackingQuality& q : r.stats.frame_quality) n += std::size_t(q.iterations);
  return n;
}

TEST(Odometry, StopsWhereTheStepIsWithinTheEstimatesNoise) {
  // Noisy depth re-pairs pixels at every step, so the steps stall at a chi-square of a few
  // instead of falling to the 1e-5 `convergence`: without the noise rule (the default) nearly
  // every level runs all its steps. 30: registration/icp.h's allowance for residuals that share
  // their errors, where a step is within one standard deviation of the estimate.
  const Sequence s = room_sequence(30);
  OdometryOptions within_noise;
  within_noise.step_noise_chi2 = 30;
  const OdometryResult stopped = track(s.frames, within_noise);
  const OdometryResult full = track(s.frames);
  ASSERT_EQ(stopped.trajectory.size(), s.frames.size());
  ASSERT_EQ(full.trajectory.size(), s.frames.size());
  EXPECT_EQ(stopped.stats.failures, 0u);
  // Measured 212 steps against 497 (0.43).
  EXPECT_LT(double(steps_taken(stopped)), 0.6 * double(steps_taken(full)));
  // The steps left out are each within one standard deviation of the estimate: the two end
  // poses differ by measured 0.57 mm and 0.007 degrees; the end is 1.2 mm and 0.007 degrees off
  // the truth, 1.1 mm and 0.001 degrees with every step.
  const Pose apart =
      full.trajectory.poses().back().pose.inverse() * stopped.trajectory.poses().back().pose;
  EXPECT_LT(apart.translation().norm(), 0.003);
  EXPECT_LT(degrees(apart), 0.03);
  const Pose error = final_error(stopped, s);
  EXPECT_LT(error.translation().norm(), 0.02);
  EXPECT_LT(degrees(error), 0.3);
}

TEST(Odometry, IsIdenticalWithOneAndTwoThreads) {
  const Sequence s = room_sequence(8);
  OdometryResult one, two;
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 1);
    one = track(s.frames);
  }
  {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, 2);
    two = track(s.frames);
  }
  ASSERT_EQ(one.trajectory.size(), two.trajectory.size());
  for (std::size_t k = 0; k < one.trajectory.size(); ++k) {
    EXPECT_EQ(one.trajectory.poses()[k].pose.matrix(), two.trajectory.poses()[k].pose.matrix());
    EXPECT_EQ(one.stats.frame_quality[k].geometric_rms_m,
              two.stats.frame_quality[k].geometric_rms_m);
  }
}

TEST(Odometry, OptionsOutOfRangeAreErrorsThatNameTheOption) {
  OdometryOptions o;
  o.iterations = {};
  try {
    o.check();
    FAIL() << "no error for empty iterations";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("iterations"), std::string::npos);
  }
  OdometryOptions bad_width;
  bad_width.max_width = 0;
  EXPECT_THROW(FrameTracker(kCamera, bad_width), InputError);
  OdometryOptions bad_stop;
  bad_stop.step_noise_chi2 = -1;
  EXPECT_THROW(bad_stop.check(), InputError);
}

TEST(Odometry, AFrameOfAnotherSizeThanTheCameraIsAnErrorNamingIt) {
  FrameTracker tracker(kCamera, {});
  Frame f;
  f.index = 3;
  f.depth_path = "depth/3.png";
  f.depth = DepthImage(100, 100, 1.0f);
  try {
    tracker.track(f);
    FAIL() << "no error for a 100x100 frame";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("depth/3.png"), std::string::npos);
  }
}

}  // namespace
}  // namespace mm
