// RGB-D odometry on sequences ray-cast at test time: the synthetic room along a robot's path (with
// Kinect-like depth noise), a flat textured wall passed sideways (the degenerate case the
// photometric term is for), and broken frames (blank, all out of range) in a sequence.

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <vector>

#include "multimesh/data/error.h"
#include "multimesh/odometry/odometry.h"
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
  // The same colour in every direction (the default, for registered colour): measured 16 cm and
  // 11 degrees (and 1 mm, 0.001 degrees with registered colour, the case it is for).
  const Pose biased = final_error(track(s.frames), s);
  EXPECT_GT(biased.translation().norm(), 0.1);
  EXPECT_GT(degrees(biased), 5.0);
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

TEST(Odometry, ABlankAndAnOutOfRangeFrameAreReportedFailuresThatStartNewSegments) {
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
  ASSERT_EQ(r.stats.segments.size(), 3u);
  EXPECT_EQ(r.stats.segments[0].last_frame, 3u);
  EXPECT_EQ(r.stats.segments[1].first_frame, 5u);
  EXPECT_EQ(r.stats.segments[1].last_frame, 7u);
  EXPECT_EQ(r.stats.segments[2].first_frame, 9u);
  EXPECT_TRUE(r.stats.frame_quality[5].keyframe);
  EXPECT_EQ(r.stats.frame_quality[5].segment, 1u);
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
  EXPECT_EQ(r.stats.segments.size(), 2u);
  EXPECT_EQ(r.trajectory.size(), 7u);  // the frame starts the new segment, at the last pose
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
