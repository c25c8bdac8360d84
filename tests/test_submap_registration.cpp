// Sub-map registration (pipeline/submap_registration.h) on a room corner rendered exactly: two
// robots' sub-maps of one corner, their keyframes placed a few centimetres and a degree off by the
// solve, are registered frame to frame and the edge holds their true relative pose; a pair that
// sees only one plane is not used; a robot's consecutive keyframes are chained. And the noise of
// closures without one, measured from their residuals (closure_noise.h).

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <fstream>
#include <random>

#include "fusion_scene.h"
#include "multimesh/data/io.h"
#include "multimesh/pipeline/closure_noise.h"
#include "multimesh/pipeline/submap_registration.h"
#include "temp_dir.h"

namespace mm {
namespace {

using pipeline::BuiltPoseGraph;
using pipeline::FusedMap;
using pipeline::GraphNode;
using pipeline::RobotFusedMap;
using pipeline::SubmapConstraint;
using pipeline::SubmapRegistrationConfig;
using pipeline::SubmapRegistrationStats;

constexpr double kDepthScale = 5000.0;

double distance_m(const Pose& a, const Pose& b) {
  return (a.translation() - b.translation()).norm();
}
double angle_deg(const Pose& a, const Pose& b) { return rotation_angle_between(a, b) * 180 / M_PI; }

Pose perturbed(const Pose& T, const Eigen::Vector3d& dt, double deg, const Eigen::Vector3d& axis) {
  Pose out = T;
  out.linear() = Eigen::AngleAxisd(deg * M_PI / 180.0, axis.normalized()) * T.linear();
  out.translation() += dt;
  return out;
}

/// Floor z = 0, walls x = 0 and y = 0, two boxes; or the floor alone.
struct Scene {
  bool corner = true;
  test::Plane floor{Eigen::Vector3d::UnitZ(), 0.0};
  test::Plane wall_x{Eigen::Vector3d::UnitX(), 0.0};
  test::Plane wall_y{Eigen::Vector3d::UnitY(), 0.0};
  test::Box box{{0.6, 0.3, 0.0}, {1.0, 0.7, 0.4}};
  test::Box tall{{0.2, 1.2, 0.0}, {0.5, 1.5, 0.9}};

  DepthImage render(const PinholeCamera& camera, const Pose& T) const {
    if (!corner) return test::render_depth(camera, T, floor);
    return test::render_depth(camera, T, floor, wall_x, wall_y, box, tall);
  }
};

/// Kinect-like axial noise (1.2 mm + 1.9 mm (z - 0.4)^2), each pixel its own.
DepthImage noisy(DepthImage depth, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> unit(0.0, 1.0);
  for (float& z : depth.data) {
    if (z > 0) z += float((0.0012 + 0.0019 * (z - 0.4) * (z - 0.4)) * unit(rng));
  }
  return depth;
}

/// Points with normals on the scene's surfaces, 1 cm apart, as a fused sub-map's mesh holds them
/// (the registration reads only the mesh's vertices and normals, to find the keyframes' views).
TriangleMesh scene_surface(const Scene& scene) {
  TriangleMesh mesh;
  const auto patch = [&](const Eigen::Vector3d& o, const Eigen::Vector3d& u,
                         const Eigen::Vector3d& v, const Eigen::Vector3d& n) {
    const int nu = int(u.norm() / 0.01), nv = int(v.norm() / 0.01);
    for (int i = 0; i < nu; ++i) {
      for (int j = 0; j < nv; ++j) {
        mesh.vertices.push_back((o + (i + 0.5) / nu * u + (j + 0.5) / nv * v).cast<float>());
        mesh.normals.push_back(n.cast<float>());
      }
    }
  };
  const Eigen::Vector3d x = Eigen::Vector3d::UnitX(), y = Eigen::Vector3d::UnitY(),
                        z = Eigen::Vector3d::UnitZ();
  patch({0, 0, 0}, 4 * x, 4 * y, z);
  if (scene.corner) {
    patch({0, 0, 0}, 4 * y, 2 * z, x);
    patch({0, 0, 0}, 4 * x, 2 * z, y);
    patch({0.6, 0.3, 0.4}, 0.4 * x, 0.4 * y, z);
    patch({1.0, 0.3, 0.0}, 0.4 * y, 0.4 * z, x);
    patch({0.6, 0.7, 0.0}, 0.4 * x, 0.4 * z, y);
    patch({0.2, 1.2, 0.9}, 0.3 * x, 0.3 * y, z);
    patch({0.5, 1.2, 0.0}, 0.3 * y, 0.9 * z, x);
  }
  return mesh;
}

/// Robots whose odometry frame is the world's, each one sub-map of the scene seen from its
/// keyframes (true poses `truth`), with solved poses `solved` for the registration to start from.
class TwoRobots {
 public:
  TwoRobots(const Scene& scene, const std::vector<std::vector<Pose>>& truth,
            const std::vector<std::vector<Pose>>& solved)
      : TwoRobots(std::vector<Scene>(truth.size(), scene), truth, solved) {}

  /// Robot r in scenes[r]. The sub-maps' surfaces are all the first scene's (they serve only to
  /// find which keyframes see one another).
  TwoRobots(const std::vector<Scene>& scenes, const std::vector<std::vector<Pose>>& truth,
            const std::vector<std::vector<Pose>>& solved)
      : dir_("submap_registration") {
    camera_ = test::test_camera();
    camera_.depth_scale = kDepthScale;
    const TriangleMesh surface = scene_surface(scenes.front());
    unsigned seed = 1;
    for (std::size_t r = 0; r < truth.size(); ++r) {
      const Scene& scene = scenes[r];
      const std::string id(1, char('a' + r));
      RobotRecording& rec = recordings_.emplace_back();
      rec.id = id;
      rec.camera = camera_;
      rec.sequence_dir = dir_ / id;
      std::filesystem::create_directories(rec.sequence_dir / "depth");
      std::string list;
      std::vector<GraphNode>& nodes = built_.nodes[id];
      for (std::size_t k = 0; k < truth[r].size(); ++k) {
        const double stamp = 100.0 + double(k);
        const std::string name = "depth/" + std::to_string(k) + ".png";
        write_depth_png(rec.sequence_dir / name, noisy(scene.render(camera_, truth[r][k]), seed++),
                        kDepthScale);
        list += std::to_string(stamp) + " " + name + "\n";
        const Key key = make_key(char('a' + r), k);
        nodes.push_back({stamp, truth[r][k], key, true});  // odometry = truth: frames agree
        solved_.vertices[key] = solved[r][k];
      }
      std::ofstream(rec.sequence_dir / "depth.txt") << list;
      FusedMap& map = maps_.emplace_back();
      map.mesh = surface;
      map.submaps.push_back(
          {100.0, 100.0 + double(truth[r].size() - 1), 0, surface.num_vertices(), 0, 0});
    }
  }

  /// The registration as the back end runs it; `groups` is each robot's group (all one by
  /// default).
  std::vector<SubmapConstraint> run(SubmapRegistrationConfig config, SubmapRegistrationStats& stats,
                                    std::vector<int> groups = {}) const {
    groups.resize(recordings_.size(), 0);
    // As the back end runs it: the loop closures' noise as the ICP's prior.
    config.icp.prior_translation_sigma = 0.005;
    config.icp.prior_rotation_sigma = 0.005;
    std::vector<RobotFusedMap> robots;
    for (std::size_t r = 0; r < recordings_.size(); ++r) {
      robots.push_back({&recordings_[r], &maps_[r], groups[r]});
    }
    return register_overlapping_submaps(robots, built_, solved_, config, 0.01, stats);
  }

 private:
  test::TempDir dir_;
  PinholeCamera camera_;
  std::vector<RobotRecording> recordings_;
  std::vector<FusedMap> maps_;
  BuiltPoseGraph built_;
  PoseGraph solved_;
};

const Pose kViewA = test::look_at({2.2, 2.0, 1.4}, {0.5, 0.5, 0.3});
const Pose kViewB = test::look_at({2.4, 1.7, 1.5}, {0.6, 0.7, 0.2});

TEST(SubmapRegistration, TwoRobotsSubmapsOfOneCornerMeetFromCentimetresAndADegreeOff) {
  // The solve left robot b's keyframe 3 cm and 1 degree off: the registration's edge says where
  // b's keyframe is relative to a's.
  const Pose b_solved = perturbed(kViewB, {0.02, -0.015, 0.015}, 1.0, {1, 2, 3});
  SubmapRegistrationStats stats;
  // The back end registers, solves, and registers again from the solve: here the solve of a
  // two-keyframe graph puts b where the first registration says.
  const TwoRobots first(Scene{}, {{kViewA}, {kViewB}}, {{kViewA}, {b_solved}});
  const std::vector<SubmapConstraint> first_round = first.run({}, stats);
  ASSERT_EQ(first_round.size(), 1u);
  EXPECT_GT(first_round[0].translation_change, 0.015);  // it moved towards the truth
  const Pose b_round_2 = kViewA * first_round[0].edge.measurement;
  const TwoRobots robots(Scene{}, {{kViewA}, {kViewB}}, {{kViewA}, {b_round_2}});
  const std::vector<SubmapConstraint> constraints = robots.run({}, stats);
  ASSERT_EQ(constraints.size(), 1u);
  EXPECT_EQ(stats.submap_pairs, 1u);
  const SubmapConstraint& c = constraints[0];
  EXPECT_EQ(c.edge.from, make_key('a', 0));
  EXPECT_EQ(c.edge.to, make_key('b', 0));
  const Pose truth = kViewA.inverse() * kViewB;
  // Kinect-like noise at 1.5-3 m over thousands of pairs; the 5 mm prior holds the first round
  // between its start and the truth, the second starts close.
  EXPECT_LT(distance_m(c.edge.measurement, truth), 3e-3);
  EXPECT_LT(angle_deg(c.edge.measurement, truth), 0.1);
  // Its information is what its pairs measured: millimetres, every direction held.
  const Eigen::Matrix<double, 6, 6> covariance = c.edge.information.inverse();
  for (int k = 0; k < 3; ++k) EXPECT_LT(std::sqrt(covariance(k, k)), 3e-3) << "axis " << k;
}

TEST(SubmapRegistration, APairThatSeesOnePlaneDoesNotSlideAlongItAndItsInformationSaysSo) {
  // Two views of the floor alone, the second's solved pose 2 cm off along the floor: the height
  // and the two tilts are measured, sliding along the floor and turning about its normal are not.
  // The prior (the solve's pose) holds the slide where the solve put it, and the edge's
  // information is all in the measured directions: the graph is not told where along the floor
  // the second view is.
  const Pose a = test::look_at({1.5, 1.5, 1.5}, {1.6, 1.6, 0.0});
  const Pose b = test::look_at({1.7, 1.4, 1.5}, {1.8, 1.5, 0.0});
  const Pose b_solved = perturbed(b, {0.02, 0.0, 0.0}, 0.0, {0, 0, 1});
  Scene floor_only;
  floor_only.corner = false;
  const TwoRobots robots(floor_only, {{a}, {b}}, {{a}, {b_solved}});
  SubmapRegistrationStats stats;
  const std::vector<SubmapConstraint> constraints = robots.run({}, stats);
  ASSERT_EQ(constraints.size(), 1u);
  const Pose start = a.inverse() * b_solved;
  const Pose truth = a.inverse() * b;
  const Pose& measured = constraints[0].edge.measurement;
  // The floor's normal in a's camera: the height along it is corrected, the slide is not.
  const Eigen::Vector3d up = a.linear().transpose() * Eigen::Vector3d::UnitZ();
  const Eigen::Vector3d off = measured.translation() - truth.translation();
  EXPECT_LT(std::abs(off.dot(up)), 1e-3) << "the height is measured";
  // The prior holds the 2 cm slide to within a few millimetres of where the solve put it
  // (measured 2.7 mm): the noise of the normals is all the floor tells of it.
  EXPECT_LT((measured.translation() - start.translation()).norm(), 5e-3) << "no slide";
  // The edge's covariance (tangent of b's camera, whose optical axis is nearly the floor's
  // normal) says so: along the floor the position is known far worse than across it.
  const Eigen::Matrix<double, 6, 6> covariance = constraints[0].edge.information.inverse();
  const Eigen::Vector3d up_b = b.linear().transpose() * Eigen::Vector3d::UnitZ();
  const Eigen::Matrix3d cov_t = covariance.topLeftCorner<3, 3>();
  const double across = std::sqrt(up_b.dot(cov_t * up_b));
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov_t);
  // Measured: 0.25 mm across, 2.6 mm along (the normals' noise is what holds it at all).
  EXPECT_GT(std::sqrt(eig.eigenvalues()[2]), 5 * across);
  EXPECT_GT(std::sqrt(eig.eigenvalues()[1]), 5 * across);
}

TEST(SubmapRegistration,
     ARobotsConsecutiveKeyframesAreChainedAndTheirSubmapIsNotComparedWithItself) {
  // One robot, one sub-map, three keyframes: its keyframes are registered one to the next, never
  // to the third (the same sub-map), and each chained edge holds the true relative pose.
  const std::vector<Pose> views = {kViewA, test::look_at({2.3, 1.85, 1.45}, {0.55, 0.6, 0.25}),
                                   kViewB};
  const TwoRobots robots(Scene{}, {views}, {views});
  SubmapRegistrationStats stats;
  const std::vector<SubmapConstraint> constraints = robots.run({}, stats);
  ASSERT_EQ(constraints.size(), 2u);
  EXPECT_EQ(stats.same_robot, 2u);
  EXPECT_EQ(stats.submap_pairs, 0u);  // no pair of different sub-maps
  for (std::size_t k = 0; k < 2; ++k) {
    EXPECT_EQ(constraints[k].edge.from, make_key('a', k));
    EXPECT_EQ(constraints[k].edge.to, make_key('a', k + 1));
    const Pose truth = views[k].inverse() * views[k + 1];
    EXPECT_LT(distance_m(constraints[k].edge.measurement, truth), 3e-3);
  }
}

TEST(SubmapRegistration, TwoLookAlikeRoomsLaidOnTopOfEachOtherAreNotRegistered) {
  // Robot b is in another room of the same shape (the same walls and floor), whose two boxes
  // stand elsewhere; a wrong closure has put the two rooms in one frame. The walls and the floor
  // agree, so ICP pairs most of b's frame and stays; but b's boxes stand where a's camera saw the
  // floor and the walls behind them: the frames contradict each other.
  Scene other_room;
  other_room.box = {{0.3, 0.9, 0.0}, {0.7, 1.3, 0.4}};
  other_room.tall = {{1.1, 0.2, 0.0}, {1.4, 0.5, 0.9}};
  const TwoRobots robots({Scene{}, other_room}, {{kViewA}, {kViewB}}, {{kViewA}, {kViewB}});
  SubmapRegistrationStats stats;
  EXPECT_TRUE(robots.run({}, stats).empty());
  EXPECT_EQ(stats.candidate_pairs, 1u);
  EXPECT_EQ(stats.contradicted, 1u);
  // Every other gate passes it: without the free-space test it would be an edge, holding b where
  // the wrong closure put it.
  SubmapRegistrationConfig open_gate;
  open_gate.max_free_space_violation = 1.0;
  const std::vector<SubmapConstraint> false_overlap = robots.run(open_gate, stats);
  ASSERT_EQ(false_overlap.size(), 1u);
  EXPECT_GT(false_overlap[0].free_space_violation, 0.1) << "measured";
  EXPECT_GT(false_overlap[0].overlap, 0.5) << "measured";
  // The same two views of one room are registered (the first test), and contradict little.
  const TwoRobots same_room(Scene{}, {{kViewA}, {kViewB}}, {{kViewA}, {kViewB}});
  const std::vector<SubmapConstraint> kept = same_room.run({}, stats);
  ASSERT_EQ(kept.size(), 1u);
  EXPECT_LT(kept[0].free_space_violation, 0.01) << "measured";
}

TEST(SubmapRegistration, RobotsOfDifferentGroupsAreNeverCompared) {
  // Robots the robust initialisation did not place together are not in one frame: their views
  // may seem to overlap where they lie, and must not be registered (the same two robots are
  // registered when they are of one group: the first test).
  const TwoRobots robots(Scene{}, {{kViewA}, {kViewB}}, {{kViewA}, {kViewB}});
  SubmapRegistrationStats stats;
  EXPECT_TRUE(robots.run({}, stats, {0, 1}).empty());
  EXPECT_EQ(stats.candidate_pairs, 0u);
  EXPECT_TRUE(robots.run({}, stats, {-1, -1}).empty());  // each placed with no other robot
  EXPECT_EQ(robots.run({}, stats, {1, 1}).size(), 1u);
}

TEST(ClosureNoise, TheNoiseOfClosuresIsMeasuredFromTheirResidualsAndOutliersAreClipped) {
  // 200 closures between poses that are all at the identity, measured with 15 mm and 0.7 degrees
  // of noise per axis, and 60 outliers metres and tens of degrees off: the estimate is the
  // inliers' noise (the solve is exact here, so nothing of it was absorbed).
  std::mt19937 rng(7);
  std::normal_distribution<double> unit(0.0, 1.0);
  std::uniform_real_distribution<double> wide(-2.0, 2.0);
  PoseGraph graph;
  std::vector<std::size_t> edges;
  for (int i = 0; i < 260; ++i) {
    const bool outlier = i >= 200;
    const double st = outlier ? 1.0 : 0.015, sr = outlier ? 0.6 : 0.7 * M_PI / 180;
    const Eigen::Vector3d t(st * unit(rng), st * unit(rng), st * unit(rng));
    const Eigen::Vector3d w(sr * unit(rng), sr * unit(rng), sr * unit(rng));
    Pose z = Pose::Identity();
    z.linear() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
    z.translation() = outlier ? Eigen::Vector3d(wide(rng), wide(rng), wide(rng)) : t;
    graph.vertices[make_key('a', 2 * i)] = Pose::Identity();
    graph.vertices[make_key('a', 2 * i + 1)] = Pose::Identity();
    PoseGraphEdge edge;
    edge.from = make_key('a', 2 * i);
    edge.to = make_key('a', 2 * i + 1);
    edge.measurement = z;
    graph.edges.push_back(edge);
    edges.push_back(graph.edges.size() - 1);
  }
  const pipeline::ClosureNoiseEstimate e = pipeline::estimate_closure_noise(graph, edges);
  EXPECT_EQ(e.closures, 260u);
  // Clipping at the 99 % bound leaves the inliers' tails out too (a 1 % truncation shrinks the
  // estimate by a few per cent; measured 14.6 mm and 0.68 degrees).
  EXPECT_NEAR(e.translation_sigma, 0.015, 0.0015);
  EXPECT_NEAR(e.rotation_sigma * 180 / M_PI, 0.7, 0.07);
  EXPECT_EQ(pipeline::estimate_closure_noise(graph, {0, 1, 2, 3, 4}).closures, 0u);
}

}  // namespace
}  // namespace mm
