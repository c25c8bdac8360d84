// Loop-closure detection on views ray-cast at test time: a textured room seen by two robots, a
// pair of identical boxes that look alike from two places, thread counts, bad input.

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>

#include "fusion_scene.h"
#include "multimesh/data/dataset.h"
#include "multimesh/data/error.h"
#include "multimesh/data/progress.h"
#include "multimesh/loops/detect.h"
#include "multimesh/loops/keyframes.h"
#include "multimesh/render/ray_caster.h"
#include "multimesh/synth/scene.h"
#include "multimesh/synth/synthetic_dataset.h"
#include "temp_dir.h"
#include "thread_ranks.h"

namespace mm::loops {
namespace {

double angle_deg(const Pose& a, const Pose& b) {
  return Eigen::AngleAxisd(a.linear().transpose() * b.linear()).angle() * 180.0 / M_PI;
}

PinholeCamera half_vga() { return {320, 240, 262.5, 262.5, 159.5, 119.5, 5000.0}; }

/// A keyframe ray-cast from `T_world_camera`, with the synthetic generator's Kinect-like depth
/// noise when `noise_seed` is not 0.
Keyframe render_keyframe(const render::RayCaster& caster, const Pose& T_world_camera, double stamp,
                         std::uint64_t noise_seed) {
  const PinholeCamera camera = half_vga();
  const render::RenderedView view = caster.render(camera, T_world_camera);
  DepthImage depth = view.depth;
  if (noise_seed != 0) depth = synth::add_depth_noise(depth, view.normal, camera, {}, noise_seed);
  return make_keyframe(0, stamp, camera, depth, render::shaded_color(view, camera), {});
}

struct View {
  Pose T_world_camera;
  double stamp;
};

RobotKeyframes render_robot(const render::RayCaster& caster, const std::string& id,
                            const std::vector<View>& views, std::uint64_t noise_seed) {
  RobotKeyframes robot;
  robot.robot_id = id;
  for (const View& v : views) {
    robot.keyframes.push_back(render_keyframe(
        caster, v.T_world_camera, v.stamp, noise_seed ? noise_seed + robot.keyframes.size() : 0));
  }
  return robot;
}

class Room : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { Progress::set_enabled(false); }
  Room() : caster_(synth::make_indoor_scene({}, 1)) {}

  /// Robot a sees the room's far corner twice (10 s apart) and the opposite wall once; robot b
  /// sees the corner from 30 cm and 15 degrees away and a third wall.
  std::vector<RobotKeyframes> robots() const {
    const Eigen::Vector3d corner(6.5, 5.0, 0.8);
    std::vector<View> a = {
        {test::look_at({3.0, 2.5, 1.3}, corner), 0.0},
        {test::look_at({3.5, 2.0, 1.2}, {0.5, 0.5, 0.8}), 5.0},
        {test::look_at({3.1, 2.3, 1.35}, corner + Eigen::Vector3d(0, -0.3, 0)), 10.0}};
    std::vector<View> b = {
        {test::look_at({3.3, 2.4, 1.2}, corner + Eigen::Vector3d(-0.4, 0, 0)), 2.0},
        {test::look_at({3.5, 3.0, 1.2}, {0.5, 5.0, 0.8}), 6.0}};
    return {render_robot(caster_, "a", a, 11), render_robot(caster_, "b", b, 21)};
  }
  /// The true T_ci_cj of a closure between the views of robots().
  Pose truth(const ClosureEvidence& e) const {
    return pose_of(e.closure.robot_i, e.closure.stamp_i).inverse() *
           pose_of(e.closure.robot_j, e.closure.stamp_j);
  }
  Pose pose_of(const std::string& robot, double stamp) const {
    const Eigen::Vector3d corner(6.5, 5.0, 0.8);
    if (robot == "a" && stamp == 0.0) return test::look_at({3.0, 2.5, 1.3}, corner);
    if (robot == "a" && stamp == 5.0) return test::look_at({3.5, 2.0, 1.2}, {0.5, 0.5, 0.8});
    if (robot == "a") return test::look_at({3.1, 2.3, 1.35}, corner + Eigen::Vector3d(0, -0.3, 0));
    if (stamp == 2.0) return test::look_at({3.3, 2.4, 1.2}, corner + Eigen::Vector3d(-0.4, 0, 0));
    return test::look_at({3.5, 3.0, 1.2}, {0.5, 5.0, 0.8});
  }

  render::RayCaster caster_;
};

TEST_F(Room, ClosuresBetweenViewsOfTheSameCornerMatchTheTruePose) {
  const LoopDetection d = detect_loop_closures(robots(), {});
  // The corner is seen three times (a at 0 s and 10 s, b at 2 s): three closures, two of them
  // between the robots; the other walls are seen once each.
  ASSERT_EQ(d.closures.size(), 3u);
  std::size_t inter = 0;
  for (const ClosureEvidence& e : d.closures) {
    SCOPED_TRACE(e.closure.robot_i + " " + std::to_string(e.closure.stamp_i) + " " +
                 e.closure.robot_j + " " + std::to_string(e.closure.stamp_j));
    inter += e.closure.robot_i != e.closure.robot_j;
    const Pose T = truth(e);
    // Kinect-like noise on thousands of pairs: millimetres and a tenth of a degree (measured
    // 1.6-2.3 mm and 0.05-0.10 degrees); the targets are 5 cm and 3 degrees.
    EXPECT_LT((e.closure.T_ci_cj.translation() - T.translation()).norm(), 0.005);
    EXPECT_LT(angle_deg(e.closure.T_ci_cj, T), 0.2);
    EXPECT_GE(e.inliers, 15u);
    EXPECT_GT(e.overlap, 0.25);
    // The registration's information holds every direction, to millimetres: its standard
    // deviations (measured 3-4 mm along camera x) are of the size of the errors, neither microns
    // nor centimetres.
    const Eigen::Matrix<double, 6, 6> covariance = e.information.inverse();
    for (int k = 0; k < 3; ++k) {
      EXPECT_GT(std::sqrt(covariance(k, k)), 2e-4);
      EXPECT_LT(std::sqrt(covariance(k, k)), 0.01);
    }
  }
  EXPECT_EQ(inter, 2u);
  EXPECT_EQ(d.stats.verified, 3u);
}

// One robot's six keyframes of the corner, 0.2 s and 5 cm apart, with an unbridged break in its
// odometry after the third. Place recognition with one candidate per keyframe proposes at most six
// of the nine pairs across the break; relocalisation verifies all nine, each at its true pose.
TEST_F(Room, EveryPairAcrossAnUnbridgedBreakIsVerified) {
  const Eigen::Vector3d corner(6.5, 5.0, 0.8);
  std::vector<View> views;
  for (int i = 0; i < 6; ++i) {
    views.push_back({test::look_at({3.0 + 0.05 * i, 2.5, 1.3}, corner), 0.2 * i});
  }
  std::vector<RobotKeyframes> robots = {render_robot(caster_, "a", views, 31)};
  robots[0].segment_starts = {0.5};
  LoopOptions options;
  options.candidates_per_keyframe = 1;
  const LoopDetection d = detect_loop_closures(robots, options);
  EXPECT_GT(d.stats.relocalisation_candidates, 0u);
  ASSERT_EQ(d.closures.size(), 9u);
  for (const ClosureEvidence& e : d.closures) {
    EXPECT_LT(e.closure.stamp_i, 0.5);
    EXPECT_GT(e.closure.stamp_j, 0.5);
    const Pose T =
        views[std::size_t(std::lround(e.closure.stamp_i / 0.2))].T_world_camera.inverse() *
        views[std::size_t(std::lround(e.closure.stamp_j / 0.2))].T_world_camera;
    EXPECT_LT((e.closure.T_ci_cj.translation() - T.translation()).norm(), 0.005);  // metres
    EXPECT_LT(angle_deg(e.closure.T_ci_cj, T), 0.2);
  }
  options.relocalisation_keyframes = 0;
  EXPECT_LT(detect_loop_closures(robots, options).closures.size(), 9u);
}

TEST_F(Room, TheSameClosuresWithOneAndTwoThreads) {
  const std::vector<RobotKeyframes> input = robots();
  auto run = [&](int threads) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    return detect_loop_closures(input, {}).closures;
  };
  const std::vector<ClosureEvidence> one = run(1), two = run(2);
  ASSERT_EQ(one.size(), two.size());
  ASSERT_FALSE(one.empty());
  for (std::size_t k = 0; k < one.size(); ++k) {
    EXPECT_EQ(one[k].closure.T_ci_cj.matrix(), two[k].closure.T_ci_cj.matrix());
    EXPECT_EQ(one[k].information, two[k].information);
    EXPECT_EQ(one[k].inliers, two[k].inliers);
    EXPECT_EQ(one[k].score, two[k].score);
  }
}

// Over ranks (threads standing in for an mpirun's processes), each holding its own robot's
// keyframes alone: rank 0 gets the single process's closures exactly, and the others none; what
// crossed is the descriptors' words and, for the candidates, the other robot's keyframes.
TEST_F(Room, OverTwoRanksTheClosuresOfOneProcess) {
  const std::vector<RobotKeyframes> input = robots();
  const LoopDetection one = detect_loop_closures(input, {});
  ASSERT_FALSE(one.closures.empty());
  test::ThreadRanks ranks(2);
  std::vector<LoopDetection> got(2);
  std::vector<std::map<std::string, Exchange::Traffic>> traffic(2);
  ranks.run([&](Exchange& exchange) {
    std::vector<RobotKeyframes> mine = input;
    mine[1 - exchange.rank()].keyframes.clear();  // rank r owns robot r
    got[exchange.rank()] = detect_loop_closures(mine, {}, exchange);
    traffic[exchange.rank()] = exchange.traffic();
  });
  ASSERT_EQ(got[0].closures.size(), one.closures.size());
  EXPECT_TRUE(got[1].closures.empty());
  for (std::size_t k = 0; k < one.closures.size(); ++k) {
    EXPECT_EQ(got[0].closures[k].closure.robot_i, one.closures[k].closure.robot_i);
    EXPECT_EQ(got[0].closures[k].closure.stamp_j, one.closures[k].closure.stamp_j);
    EXPECT_EQ(got[0].closures[k].closure.T_ci_cj.matrix(),
              one.closures[k].closure.T_ci_cj.matrix());
    EXPECT_EQ(got[0].closures[k].information, one.closures[k].information);
    EXPECT_EQ(got[0].closures[k].inliers, one.closures[k].inliers);
    EXPECT_EQ(got[0].closures[k].score, one.closures[k].score);
  }
  EXPECT_EQ(got[0].stats.candidates, one.stats.candidates);
  EXPECT_EQ(got[0].stats.feature_verified, one.stats.feature_verified);
  // Robot b's keyframes went to rank 0, which verifies the pairs whose first keyframe is robot
  // a's. No pair has robot b's first and robot a's second (candidates are ordered by robot), so
  // rank 0 sent nothing for verification.
  EXPECT_GT(traffic[1].at("loop_verification").sent, 0u);
  EXPECT_EQ(traffic[0].at("loop_verification").sent, 0u);
  EXPECT_GT(traffic[1].at("loop_descriptors").sent, 0u);
}

/// Two identical textured boxes 2.5 m apart on a floor, a third box beside the first only. Seen
/// from the same offset, the two look alike in colour and in shape: features and ICP alone align
/// them, and only what the third box does to the free space gives the look-alike away.
TEST(LookAlikes, IdenticalBoxesInDifferentPlacesAreNotAClosure) {
  Progress::set_enabled(false);
  TriangleMesh mesh;
  synth::add_box(mesh, {-1, -4, -0.1}, {7, 4, 0}, {150, 140, 120}, 0.06, 3);
  const Eigen::Vector3d shift(0, 2.5, 0);
  synth::add_box(mesh, {3, -1.5, 0}, {3.6, -0.9, 0.6}, {180, 60, 60}, 0.06, 5);
  synth::add_box(mesh, Eigen::Vector3d(3, -1.5, 0) + shift, Eigen::Vector3d(3.6, -0.9, 0.6) + shift,
                 {180, 60, 60}, 0.06, 5);
  synth::add_box(mesh, {2.9, -0.6, 0}, {3.2, -0.3, 0.9}, {60, 60, 180}, 0.06, 7);
  const render::RayCaster caster(mesh);
  // From the side, so the box shows three faces and holds every direction of motion.
  const Pose A = test::look_at({1.6, -2.2, 1.1}, {3.3, -1.0, 0.3});
  Pose B = A;
  B.translation() += shift;
  const std::vector<RobotKeyframes> robots = {render_robot(caster, "a", {{A, 0.0}}, 0),
                                              render_robot(caster, "b", {{B, 0.0}}, 0)};
  LoopOptions options;
  // With the free-space check off, the features and the registration accept the look-alike: a
  // closure 2.5 m from the truth (this is what the scene is built to show).
  options.max_free_space_violation = 1.0;
  const LoopDetection unchecked = detect_loop_closures(robots, options);
  ASSERT_EQ(unchecked.closures.size(), 1u);
  const Pose truth = A.inverse() * B;
  EXPECT_GT((unchecked.closures[0].closure.T_ci_cj.translation() - truth.translation()).norm(),
            2.0);
  // The third box stands where frame b saw floor: frame a's points on it lie in b's free space.
  const LoopDetection checked = detect_loop_closures(robots, LoopOptions{});
  EXPECT_EQ(checked.closures.size(), 0u);
  EXPECT_EQ(checked.stats.feature_verified, 1u);
}

TEST(LoopOptions, AnOptionOutOfRangeIsNamed) {
  LoopOptions o;
  o.ratio = 0;
  try {
    o.check();
    FAIL() << "ratio 0 was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("ratio"), std::string::npos) << e.what();
  }
  KeyframeOptions k;
  k.max_depth_m = 0.1;
  EXPECT_THROW(k.check(), InputError);
}

TEST(Keyframes, ARecordingWithoutColourImagesIsAnErrorNamingTheRobot) {
  const test::TempDir dir("loops_no_colour");
  std::ofstream(dir / "depth.txt") << "# timestamp path\n1.0 depth/1.png\n";
  RobotRecording robot;
  robot.id = "c";
  robot.camera = half_vga();
  robot.sequence_dir = dir.path();
  try {
    extract_keyframes(robot, nullptr, {});
    FAIL() << "a recording without rgb.txt was accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("robot c"), std::string::npos) << e.what();
  }
}

// Keyframes one per interval (0.33 s: ten frames at 30 Hz), each the interval's slowest-turning
// frame by the odometry: the camera turns 2 degrees a frame except around one frame per interval.
TEST(Keyframes, EachIntervalsKeyframeIsItsSlowestTurningFrame) {
  Progress::set_enabled(false);
  const test::TempDir dir("loops_slow_keyframes");
  synth::SynthOptions options;
  options.robots = 1;
  options.frames = 60;
  synth::generate_synthetic_dataset(dir.path(), options);
  const DatasetManifest manifest = load_dataset(dir.path());
  const RobotRecording& robot = manifest.robots.at(0);
  const std::vector<std::size_t> slow = {4, 15, 23, 36, 48, 57};
  std::vector<StampedPose> poses;
  Pose T = Pose::Identity();
  for (std::size_t i = 0; i < options.frames; ++i) {
    if (i > 0) {
      // The step into frame i: slow if it ends or starts at a slow frame.
      const bool near_slow = std::count(slow.begin(), slow.end(), i) > 0 ||
                             std::count(slow.begin(), slow.end(), i - 1) > 0;
      const double step_deg = near_slow ? 0.1 : 2.0;
      T = T * Eigen::Translation3d(0.05, 0, 0) *
          Eigen::AngleAxisd(step_deg * M_PI / 180.0, Eigen::Vector3d::UnitY());
    }
    poses.push_back({options.first_stamp + double(i) / options.frame_rate, T});
  }
  const Trajectory odometry(poses);
  std::vector<std::size_t> picked;
  for (const Keyframe& k : extract_keyframes(robot, &odometry, {}).keyframes) {
    picked.push_back(k.frame);
  }
  EXPECT_EQ(picked, slow);
  // Without odometry, each interval's first frame.
  picked.clear();
  for (const Keyframe& k : extract_keyframes(robot, nullptr, {}).keyframes) {
    picked.push_back(k.frame);
  }
  EXPECT_EQ(picked, (std::vector<std::size_t>{0, 10, 20, 30, 40, 50}));
}

TEST(Keyframes, ADepthImageOfAnotherSizeThanItsCameraIsRejected) {
  const DepthImage depth(100, 100, 1.0f);
  const ColorImage color(100, 100);
  EXPECT_THROW(make_keyframe(0, 0.0, half_vga(), depth, color, {}), std::invalid_argument);
}

}  // namespace
}  // namespace mm::loops
