// Tests of the whole-pipeline pieces: config parsing, the multi-robot pose-graph builder, the
// trajectory correction, sub-maps and their deformation, and one end-to-end run on a small
// synthetic dataset made here.

#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/progress.h"
#include "multimesh/meshing/surface_distance.h"
#include "multimesh/pipeline/closure_refinement.h"
#include "multimesh/pipeline/config.h"
#include "multimesh/pipeline/evaluation.h"
#include "multimesh/pipeline/pipeline.h"
#include "multimesh/pipeline/pose_graph_builder.h"
#include "multimesh/pipeline/robot_stages.h"
#include "multimesh/pipeline/trajectory_correction.h"
#include "multimesh/synth/scene.h"
#include "multimesh/synth/synthetic_dataset.h"
#include "temp_dir.h"

namespace fs = std::filesystem;
using namespace mm;
using namespace mm::pipeline;

namespace {

/// The test's own folder, removed when it goes out of scope (temp_dir.h).
test::TempDir temp_dir(const std::string& name) { return test::TempDir("pipeline_" + name); }

void write_text(const fs::path& file, const std::string& text) {
  std::ofstream out(file);
  out << text;
}

Pose make_pose(double tx, double ty, double tz, double yaw) {
  Pose p = Pose::Identity();
  p.linear() = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY()).toRotationMatrix();
  p.translation() = Eigen::Vector3d(tx, ty, tz);
  return p;
}

/// A straight path along x, one pose per 0.1 s, starting at `t0`, turning slowly about y.
Trajectory line_trajectory(double t0, int n) {
  std::vector<StampedPose> poses;
  for (int i = 0; i < n; ++i) poses.push_back({t0 + 0.1 * i, make_pose(0.05 * i, 0, 0, 0.01 * i)});
  return Trajectory(poses);
}

// --------------------------------------------------------------------------------- config

TEST(PipelineConfig, DefaultsRoundTripThroughYaml) {
  const test::TempDir dir = temp_dir("config_roundtrip");
  PipelineConfig config;
  config.fusion.tsdf.voxel_size = 0.015;
  config.pgo.robust = pgo::Robust::kNone;
  config.reintegrate = true;
  config.render.images_per_robot = 7;
  write_text(dir / "c.yaml", config_to_yaml(config));
  const PipelineConfig back = load_config(dir / "c.yaml");
  // Exact: numbers are written with the shortest text that reads back as the same double.
  EXPECT_EQ(back.fusion.tsdf.voxel_size, 0.015);
  EXPECT_EQ(back.pgo.robust, pgo::Robust::kNone);
  EXPECT_TRUE(back.reintegrate);
  EXPECT_EQ(back.render.images_per_robot, 7u);
  EXPECT_EQ(config_to_yaml(back), config_to_yaml(config));
}

TEST(PipelineConfig, PartialFileKeepsOtherDefaults) {
  const test::TempDir dir = temp_dir("config_partial");
  write_text(dir / "c.yaml", "fusion:\n  voxel_size: 0.03\n  truncation: 0.12\nthreads: 2\n");
  const PipelineConfig config = load_config(dir / "c.yaml");
  const PipelineConfig defaults;
  EXPECT_EQ(config.fusion.tsdf.voxel_size, 0.03);
  EXPECT_EQ(config.threads, 2);
  EXPECT_EQ(config.fusion.tsdf.max_depth, defaults.fusion.tsdf.max_depth);
  EXPECT_EQ(config.deformation.node_grid, defaults.deformation.node_grid);
}

// The message must name the file, the line and the key, so the user can fix it.
void expect_input_error(const fs::path& file, const std::string& text,
                        const std::vector<std::string>& fragments) {
  write_text(file, text);
  try {
    load_config(file);
    FAIL() << "no error for:\n" << text;
  } catch (const InputError& e) {
    const std::string message = e.what();
    for (const std::string& f : fragments) {
      EXPECT_NE(message.find(f), std::string::npos) << "'" << f << "' not in: " << message;
    }
  }
}

TEST(PipelineConfig, BadValuesNameFileLineAndKey) {
  const test::TempDir dir = temp_dir("config_errors");
  const fs::path f = dir / "bad.yaml";
  const std::string name = f.string();
  expect_input_error(f, "fusion:\n  voxel_size: -1\n", {name + ":2", "fusion.voxel_size", "> 0"});
  expect_input_error(f, "fusion:\n  voxel_size: abc\n",
                     {name + ":2", "fusion.voxel_size", "number"});
  expect_input_error(f, "pgo:\n  robust: maybe\n", {name + ":2", "pgo.robust", "gnc | none"});
  expect_input_error(f, "\n\nrender:\n  stats_every: 2.5\n", {name + ":4", "render.stats_every"});
  expect_input_error(f, "reintegrate: 3\n", {name + ":1", "reintegrate", "true or false"});
  expect_input_error(f, "fusion: 3\n", {name + ":1", "fusion", "mapping"});
  expect_input_error(f, "fusion:\n  voxel_size: [1\n", {name, "YAML"});
  expect_input_error(f, "fusion:\n  min_depth: 5\n  max_depth: 4\n",
                     {name, "fusion.min_depth", "fusion.max_depth"});
  expect_input_error(f, "pgo:\n  inlier_probability: 1\n", {"pgo.inlier_probability", "(0, 1)"});
}

TEST(PipelineConfig, UnknownKeysWarnButLoad) {
  const test::TempDir dir = temp_dir("config_unknown");
  write_text(dir / "c.yaml", "fusion:\n  voxel_sise: 0.5\n  voxel_size: 0.02\nextra: 1\n");
  const PipelineConfig config = load_config(dir / "c.yaml");
  EXPECT_EQ(config.fusion.tsdf.voxel_size, 0.02);
}

TEST(PipelineConfig, SetByDottedKey) {
  PipelineConfig config;
  set_config_value(config, "deformation.node_grid", "0.75");
  set_config_value(config, "pgo.init", "odometry");
  set_config_value(config, "reintegrate", "true");
  EXPECT_EQ(config.deformation.node_grid, 0.75);
  EXPECT_EQ(config.pgo.init, pgo::Init::kOdometry);
  EXPECT_TRUE(config.reintegrate);
  EXPECT_THROW(set_config_value(config, "deformation.node_grd", "1"), InputError);
  EXPECT_THROW(set_config_value(config, "deformation.k", "0"), InputError);
  // Every listed key can be set from the text the writer gives it.
  EXPECT_GT(config_keys().size(), 40u);
}

// --------------------------------------------------------------------------------- graph builder

TEST(PoseGraphBuilder, RobotKeyCharacters) {
  const auto single = robot_key_characters({"b", "a", "0"});
  EXPECT_EQ(single.at("b"), 'b');
  EXPECT_EQ(single.at("0"), '0');
  const auto multi = robot_key_characters({"alpha", "beta", "x"});
  EXPECT_EQ(multi.at("alpha"), 'a');
  EXPECT_EQ(multi.at("beta"), 'b');
  EXPECT_EQ(multi.at("x"), 'c');
  // Two ids with the same character are not single distinct characters.
  EXPECT_EQ(robot_key_characters({"a", "a1"}).at("a1"), 'b');
}

class HandMadeGraph : public ::testing::Test {
 protected:
  void SetUp() override {
    a_.id = "a";
    a_.odometry = line_trajectory(100.0, 30);  // 100.0 .. 102.9
    a_.keyframe_stamps = {100.0, 101.0, 102.0, 102.9};
    b_.id = "b";
    b_.odometry = line_trajectory(200.0, 20);  // 200.0 .. 201.9
    b_.keyframe_stamps = {200.0, 201.0, 201.9};
    // Line 1 a comment, line 3 blank.
    write_text(dir_ / "loop_closures.txt",
               "# robot_i stamp_i robot_j stamp_j tx ty tz qx qy qz qw\n"
               "a 100.5 b 201.0 0.1 0 0 0 0 0 1\n"  // line 2: a new node for a at 100.5
               "\n"
               "a 102.0 a 100.0 0.2 0 0 0 0 0 1\n"    // line 4: intra, both keyframes
               "c 100.0 a 100.0 0 0 0 0 0 0 1\n"      // line 5: unknown robot
               "a 105.0 b 200.0 0 0 0 0 0 0 1\n"      // line 6: no odometry at 105
               "b 200.3 a 102.9 0.3 0 0 0 0 0 1\n");  // line 7: a new node for b at 200.3
  }
  const test::TempDir dir_{"pipeline_graph"};
  RobotOdometry a_, b_;
};

TEST_F(HandMadeGraph, NodesKeysAndClosureMapping) {
  const fs::path file = dir_ / "loop_closures.txt";
  const std::vector<NumberedClosure> closures = read_numbered_closures(file);
  ASSERT_EQ(closures.size(), 5u);
  EXPECT_EQ(closures[0].line, 2u);
  EXPECT_EQ(closures[1].line, 4u);
  EXPECT_EQ(closures[4].line, 7u);

  // The noise model is set here, not taken from the defaults, so the test checks the builder's
  // formula whatever the defaults are tuned to.
  PoseGraphNoise noise;
  noise.odometry_translation_sigma = 0.002;
  noise.odometry_translation_sigma_per_sqrt_m = 0.01;
  noise.loop_rotation_sigma = 0.015;
  const BuiltPoseGraph built = build_pose_graph({a_, b_}, closures, file, noise);
  // a: keyframes 100, 101, 102, 102.9 plus closure frame 100.5 -> 5 nodes; b: 200, 201, 201.9 plus
  // 200.3 -> 4 nodes.
  ASSERT_EQ(built.nodes.at("a").size(), 5u);
  ASSERT_EQ(built.nodes.at("b").size(), 4u);
  EXPECT_EQ(built.graph.vertices.size(), 9u);
  EXPECT_EQ(built.odometry_edges, 4u + 3u);
  EXPECT_EQ(built.closures_skipped, 2u);
  const std::vector<double> a_stamps = {100.0, 100.5, 101.0, 102.0, 102.9};
  for (std::size_t i = 0; i < a_stamps.size(); ++i) {
    EXPECT_NEAR(built.nodes.at("a")[i].stamp, a_stamps[i], 1e-12);
    EXPECT_EQ(built.nodes.at("a")[i].key, make_key('a', i));
  }
  EXPECT_FALSE(built.nodes.at("a")[1].keyframe);
  EXPECT_TRUE(built.nodes.at("a")[2].keyframe);
  EXPECT_EQ(built.nodes.at("b")[1].key, make_key('b', 1));
  EXPECT_NEAR(built.nodes.at("b")[1].stamp, 200.3, 1e-12);

  // Closures 0, 1 and 4 of the file, in file order, with exact node keys.
  ASSERT_EQ(built.closure_of_edge, (std::vector<std::size_t>{0, 1, 4}));
  const auto& e0 = built.graph.edges[built.edge_of_closure[0]];
  EXPECT_EQ(e0.from, make_key('a', 1));
  EXPECT_EQ(e0.to, make_key('b', 2));
  EXPECT_EQ(e0.kind, EdgeKind::kLoopClosure);
  EXPECT_NEAR(e0.measurement.translation().x(), 0.1, 1e-15);
  const auto& e1 = built.graph.edges[built.edge_of_closure[1]];
  EXPECT_EQ(e1.from, make_key('a', 3));
  EXPECT_EQ(e1.to, make_key('a', 0));
  const auto& e2 = built.graph.edges[built.edge_of_closure[2]];
  EXPECT_EQ(e2.from, make_key('b', 1));
  EXPECT_EQ(e2.to, make_key('a', 4));

  // Odometry edges are the odometry's relative poses between the node stamps (which are entries of
  // the trajectory here, so to rounding).
  const Pose rel = a_.odometry.at(100.5)->inverse() * *a_.odometry.at(101.0);
  const auto& odo = built.graph.edges[1];
  EXPECT_EQ(odo.from, make_key('a', 1));
  EXPECT_EQ(odo.to, make_key('a', 2));
  EXPECT_EQ(odo.kind, EdgeKind::kOdometry);
  EXPECT_LT((odo.measurement.matrix() - rel.matrix()).norm(), 1e-12);
  // Information of a 0.25 m path (5 steps of 0.05 m): sigma_t^2 = 0.002^2 + 0.01^2 * 0.25.
  const double var_t = 0.002 * 0.002 + 0.01 * 0.01 * 0.25;
  EXPECT_NEAR(odo.information(0, 0), 1.0 / var_t, 1e-6 / var_t);
  EXPECT_NEAR(e0.information(3, 3), 1.0 / (0.015 * 0.015), 1e-9);
}

// ---------------------------------------------------------------------------- correction

std::vector<NodeCorrection> nodes_with(const Trajectory& odom, const std::vector<double>& stamps,
                                       const std::function<Pose(const Pose&)>& world_of) {
  std::vector<NodeCorrection> nodes;
  for (double s : stamps) nodes.push_back({s, *odom.at(s), world_of(*odom.at(s))});
  return nodes;
}

TEST(TrajectoryCorrection, IdentityCorrectionGivesOdometryBack) {
  const Trajectory odom = line_trajectory(10.0, 50);
  const TrajectoryCorrection correction(
      nodes_with(odom, {10.0, 11.0, 12.5, 14.9}, [](const Pose& p) { return p; }));
  const Trajectory out = correction.correct(odom);
  ASSERT_EQ(out.size(), odom.size());
  for (std::size_t i = 0; i < odom.size(); ++i) {
    // 1e-9: one product with an (identity to rounding) correction.
    EXPECT_LT((out.poses()[i].pose.matrix() - odom.poses()[i].pose.matrix()).norm(), 1e-9);
    EXPECT_EQ(out.poses()[i].timestamp, odom.poses()[i].timestamp);
  }
}

TEST(TrajectoryCorrection, RigidCorrectionMovesEveryPoseRigidly) {
  const Trajectory odom = line_trajectory(10.0, 50);
  Pose rigid = make_pose(1.0, -2.0, 0.5, 0.7);
  rigid.linear() = (Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitX()) * rigid.rotation()).matrix();
  const TrajectoryCorrection correction(
      nodes_with(odom, {10.5, 12.0, 14.0}, [&](const Pose& p) { return rigid * p; }));
  for (const StampedPose& p : odom.poses()) {
    // Before the first node, between nodes and after the last: the same rigid map (1e-9: slerp
    // between equal rotations and a few products).
    const Pose moved = correction.correct(p.timestamp, p.pose);
    EXPECT_LT((moved.matrix() - (rigid * p.pose).matrix()).norm(), 1e-9);
  }
}

TEST(TrajectoryCorrection, InterpolatesBetweenNodes) {
  const Trajectory odom = line_trajectory(0.0, 11);
  // Correction: a translation growing from 0 at t = 0 to (1, 0, 0) at t = 1 and a yaw to 0.2 rad.
  std::vector<NodeCorrection> nodes = {
      {0.0, *odom.at(0.0), *odom.at(0.0)},
      {1.0, *odom.at(1.0), make_pose(1, 0, 0, 0.2) * *odom.at(1.0)}};
  const TrajectoryCorrection correction(nodes);
  const Pose c = correction.correction_at(0.25);
  // Linear in translation, slerp in rotation: a quarter of each (1e-12: closed form).
  EXPECT_NEAR(c.translation().x(), 0.25, 1e-12);
  EXPECT_NEAR(Eigen::AngleAxisd(c.rotation()).angle(), 0.05, 1e-12);
}

// ------------------------------------------------------------------------------ mesh metrics

TriangleMesh cube(double half_side, double cell) {
  TriangleMesh mesh;
  const Eigen::Vector3d h = Eigen::Vector3d::Constant(half_side);
  synth::add_box(mesh, -h, h, Eigen::Vector3d(0.5, 0.5, 0.5), cell, 1);
  return mesh;
}

/// Distance from p (outside or on) to the solid cube [-h, h]^3: the clamp is its nearest point.
double distance_to_cube(const Eigen::Vector3d& p, double h) {
  const Eigen::Vector3d q = p.cwiseMax(-h).cwiseMin(h);
  return (p - q).norm();
}

TEST(MeshFigures, AccuracyIsTheExactDistanceToTheReference) {
  const TriangleMesh reference = cube(0.5, 0.1);
  // Outside the reference: samples near the map's edges and corners are nearest to the
  // reference's edges and corners, so every region of the point-triangle distance is exercised.
  const TriangleMesh map = cube(0.52, 0.05);
  const double spacing = 0.02;
  const std::vector<Eigen::Vector3d> samples = meshing::sample_surface(map, {spacing});
  ASSERT_GT(samples.size(), 10000u);
  double expected = 0;
  for (const Eigen::Vector3d& p : samples) expected += distance_to_cube(p, 0.5);
  expected /= double(samples.size());
  const MeshFigures f = mesh_figures(map, reference, 0.05, spacing);
  // Same samples, exact distances both ways: only float storage of the vertices differs.
  EXPECT_NEAR(f.accuracy_mean_m, expected, 1e-6);
  EXPECT_GT(f.accuracy_mean_m, 0.02);  // corners and edges are farther than the faces' 2 cm
  EXPECT_NEAR(f.accuracy_median_m, 0.02, 1e-6);
  EXPECT_EQ(f.map_triangles, map.num_triangles());
}

TEST(MeshFigures, CompletenessCountsReferenceWithinThreshold) {
  const TriangleMesh reference = cube(0.5, 0.1);
  const ReferenceSurface surface(reference, 0.02);
  // Area 6 m^2 at one sample per 4 cm^2: about 15000 samples.
  EXPECT_NEAR(double(surface.samples()), 6.0 / (0.02 * 0.02), 300.0);
  // An inset cube 4 cm inside: every reference point is 4 cm or more from it, at most
  // 4 sqrt(3) = 6.9 cm (the corners).
  EXPECT_NEAR(surface.figures(cube(0.46, 0.05), 0.035).completeness, 0.0, 1e-12);
  EXPECT_NEAR(surface.figures(cube(0.46, 0.05), 0.07).completeness, 1.0, 1e-12);
  // 3 cm inside at 4 cm: out of reach are only bands along the reference's edges, where the
  // distance sqrt(3^2 + e^2) cm to the inset edge passes 4 cm (e > 2.65 of the 3 cm): about 1.4%
  // of the area. The same samples (seed, spacing) against the solid inset cube give the fraction.
  std::size_t within = 0;
  const std::vector<Eigen::Vector3d> samples = meshing::sample_surface(reference, {0.02});
  for (const Eigen::Vector3d& p : samples) within += distance_to_cube(p, 0.47) <= 0.04;
  const double expected = double(within) / double(samples.size());
  EXPECT_NEAR(expected, 0.986, 0.005);
  EXPECT_NEAR(surface.figures(cube(0.47, 0.05), 0.04).completeness, expected, 1e-12);
}

}  // namespace

// ------------------------------------------------------------------------------ end to end

namespace {

/// The small synthetic dataset of the end-to-end tests.
synth::SynthOptions small_synthetic() {
  synth::SynthOptions options;
  options.robots = 2;
  options.frames = 60;
  options.seed = 7;
  // Quarter VGA halved again: 160x120 keeps the test well under a minute in Release.
  options.camera = PinholeCamera{160, 120, 131.25, 131.25, 79.5, 59.5, 5000.0};
  options.keyframe_every = 3;
  options.closures.min_frame_gap = 30;
  options.closures.min_spacing = 4;
  return options;
}

PipelineConfig small_config() {
  PipelineConfig config;
  config.fusion.tsdf.voxel_size = 0.03;
  config.fusion.tsdf.truncation = 0.12;
  config.render.enabled = false;
  config.evaluation.groundtruth_fusion = false;
  config.evaluation.sample_spacing = 0.05;  // coarse mesh metrics: these tests check the ATE
  return config;
}

// ------------------------------------------------------------------------------- sub-maps

TEST(RobotStages, SubmapsSplitThePathAndTileTheMesh) {
  Progress::set_enabled(false);
  const test::TempDir dir = temp_dir("submaps");
  synth::SynthOptions options = small_synthetic();
  options.robots = 1;
  synth::generate_synthetic_dataset(dir / "data", options);
  const DatasetManifest manifest = load_dataset(dir / "data");
  const RobotRecording& robot = manifest.robots.at(0);
  const Trajectory odometry = read_tum_trajectory(*robot.odometry);
  FusionConfig config = small_config().fusion;
  config.submap_length = 0;
  const FusedMap one = fuse_robot(robot, odometry, config, "one");
  ASSERT_EQ(one.submaps.size(), 1u);
  const double length = 1.0;
  config.submap_length = length;
  const FusedMap split = fuse_robot(robot, odometry, config, "split");
  // A sub-map closes at the first frame that takes its path to `length`, so each full one spans
  // between `length` and `length` plus one frame's step; the last may be short.
  double path = 0, step = 0;
  for (std::size_t i = 1; i < split.fused_stamps.size(); ++i) {
    const double d = (odometry.at(split.fused_stamps[i])->translation() -
                      odometry.at(split.fused_stamps[i - 1])->translation())
                         .norm();
    path += d;
    step = std::max(step, d);
  }
  ASSERT_GE(path, 3 * length) << "the test needs a path of a few sub-maps";
  EXPECT_GE(double(split.submaps.size()), std::floor(path / (length + step)));
  EXPECT_LE(double(split.submaps.size()), std::floor(path / length) + 1);
  // They tile the frames, the vertices and the triangles in order, and each triangle stays in
  // its own sub-map.
  std::size_t vertex = 0, triangle = 0;
  double previous_last = -1;
  for (const Submap& s : split.submaps) {
    EXPECT_EQ(s.first_vertex, vertex);
    EXPECT_EQ(s.first_triangle, triangle);
    EXPECT_GT(s.first_stamp, previous_last);
    EXPECT_LE(s.first_stamp, s.last_stamp);
    for (std::size_t t = s.first_triangle; t < s.end_triangle; ++t) {
      for (int c = 0; c < 3; ++c) {
        ASSERT_GE(std::size_t(split.mesh.triangles[t][c]), s.first_vertex);
        ASSERT_LT(std::size_t(split.mesh.triangles[t][c]), s.end_vertex);
      }
    }
    vertex = s.end_vertex;
    triangle = s.end_triangle;
    previous_last = s.last_stamp;
  }
  EXPECT_EQ(vertex, split.mesh.num_vertices());
  EXPECT_EQ(triangle, split.mesh.num_triangles());
  EXPECT_EQ(split.submaps.front().first_stamp, split.fused_stamps.front());
  EXPECT_EQ(split.submaps.back().last_stamp, split.fused_stamps.back());
  EXPECT_EQ(split.mesh.colors.size(), split.mesh.num_vertices());
  EXPECT_EQ(split.mesh.normals.size(), split.mesh.num_vertices());
  // Each place is meshed once per sub-map that saw it: more surface than one map, not less.
  EXPECT_GE(split.mesh.num_triangles(), one.mesh.num_triangles());
}

/// A 1 m x 1 m wall at z = 2 m (camera frame of the identity pose), shifted by `dx` along x.
TriangleMesh wall(double dx) {
  TriangleMesh mesh;
  constexpr int n = 21;
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      mesh.vertices.emplace_back(float(-0.5 + i * 0.05 + dx), float(-0.5 + j * 0.05), 2.0f);
    }
  }
  for (int j = 0; j + 1 < n; ++j) {
    for (int i = 0; i + 1 < n; ++i) {
      const int a = j * n + i;
      mesh.triangles.emplace_back(a, a + 1, a + n);
      mesh.triangles.emplace_back(a + 1, a + n + 1, a + n);
    }
  }
  return mesh;
}

/// Worst distance of the vertices [first, end) of `mesh` from the wall at dx = 0.
double worst_off_the_true_wall(const TriangleMesh& mesh, std::size_t first, std::size_t end) {
  const TriangleMesh truth = wall(0);
  double worst = 0;
  for (std::size_t v = first; v < end; ++v) {
    worst = std::max(worst, double((mesh.vertices[v] - truth.vertices[v - first]).norm()));
  }
  return worst;
}

TEST(RobotStages, EachSubmapFollowsTheKeyframesThatSawIt) {
  // A loop's two visits of one wall: the odometry is exact for the first visit (t = 0..1) and has
  // drifted 15 cm along x by the second (t = 2..3), so the second copy was fused 15 cm off. The
  // optimised poses are the truth. A sub-map per visit moves each copy by its own keyframes'
  // correction, back onto the wall; one map for both can only move them alike (every keyframe
  // sees both copies), and leaves each about half the drift off.
  Progress::set_enabled(false);
  const double drift = 0.15;
  std::vector<deform::Keyframe> keyframes;
  for (double t : {0.0, 0.5, 1.0, 2.0, 2.5, 3.0}) {
    deform::Keyframe kf;
    kf.timestamp = t;
    kf.T_odom_camera = Pose(Eigen::Translation3d(t < 1.5 ? 0.0 : drift, 0, 0));
    kf.T_world_camera_optimised = Pose::Identity();
    keyframes.push_back(kf);
  }
  FusedMap fused;
  fused.mesh = wall(0);
  append_mesh(fused.mesh, wall(drift));
  const std::size_t half = wall(0).num_vertices();
  const std::size_t half_triangles = wall(0).num_triangles();
  fused.submaps = {Submap{0.0, 1.0, 0, half, 0, half_triangles},
                   Submap{2.0, 3.0, half, 2 * half, half_triangles, 2 * half_triangles}};
  const PinholeCamera camera{320, 240, 262.5, 262.5, 159.5, 119.5, 5000.0};
  deform::DeformationOptions options;
  options.node_grid = 0.25;
  const DeformedMap split = deform_robot(fused, keyframes, camera, options);
  ASSERT_EQ(split.mesh.num_vertices(), 2 * half);
  EXPECT_TRUE(split.mesh.triangles == fused.mesh.triangles);
  // Each sub-map's correction is rigid (one translation for all its keyframes), which eq. 11-13
  // follow exactly up to the solver's tolerance: 0.1 mm.
  EXPECT_LT(worst_off_the_true_wall(split.mesh, 0, half), 1e-4);
  EXPECT_LT(worst_off_the_true_wall(split.mesh, half, 2 * half), 1e-4);

  fused.submaps = {Submap{0.0, 3.0, 0, 2 * half, 0, 2 * half_triangles}};
  const DeformedMap one = deform_robot(fused, keyframes, camera, options);
  // Both copies move by the mean correction, -7.5 cm: each stays a few centimetres off.
  EXPECT_GT(worst_off_the_true_wall(one.mesh, 0, half), 0.03);
  EXPECT_GT(worst_off_the_true_wall(one.mesh, half, 2 * half), 0.03);
}

// ------------------------------------------------------------------- closure refinement

/// A small synthetic dataset with inlier closures only, its pose graph and its true poses.
struct ClosureFixture {
  explicit ClosureFixture(const std::string& name) : dir("pipeline_" + name) {
    Progress::set_enabled(false);
    synth::SynthOptions options = small_synthetic();
    options.closures.outlier_ratio = 0.0;
    synth::generate_synthetic_dataset(dir / "data", options);
    manifest = load_dataset(dir / "data");
    closures = read_numbered_closures(*manifest.loop_closures);
    for (const RobotRecording& robot : manifest.robots) {
      const Trajectory odometry = read_tum_trajectory(*robot.odometry);
      std::vector<double> keyframes;
      for (std::size_t i = 0; i < odometry.size(); i += 10)
        keyframes.push_back(odometry.poses()[i].timestamp);
      inputs.push_back({robot.id, odometry, keyframes});
      truth.emplace(robot.id, read_tum_trajectory(*robot.groundtruth));
    }
    rebuild();
  }

  void rebuild() {
    built = build_pose_graph(inputs, closures, *manifest.loop_closures, PoseGraphNoise{});
  }

  /// Rms error of the graph's closure measurements against the true relative poses.
  std::pair<double, double> closure_error_m_deg(const PoseGraph& graph) const {
    double t2 = 0, r2 = 0;
    for (std::size_t c = 0; c < built.edge_of_closure.size(); ++c) {
      const LoopClosure& lc = closures[built.closure_of_edge[c]].closure;
      const Pose T_true =
          truth.at(lc.robot_i).at(lc.stamp_i)->inverse() * *truth.at(lc.robot_j).at(lc.stamp_j);
      const Pose& measured = graph.edges[built.edge_of_closure[c]].measurement;
      t2 += (measured.translation() - T_true.translation()).squaredNorm();
      const double deg = rotation_angle_between(measured, T_true) * 180.0 / M_PI;
      r2 += deg * deg;
    }
    const double n = double(built.edge_of_closure.size());
    return {std::sqrt(t2 / n), std::sqrt(r2 / n)};
  }

  ClosureRefinementConfig config() const {
    ClosureRefinementConfig c;
    c.icp.prior_translation_sigma = PoseGraphNoise{}.loop_translation_sigma;
    c.icp.prior_rotation_sigma = PoseGraphNoise{}.loop_rotation_sigma;
    return c;
  }

  test::TempDir dir;
  DatasetManifest manifest;
  std::vector<NumberedClosure> closures;
  std::vector<RobotOdometry> inputs;
  std::map<std::string, Trajectory> truth;
  BuiltPoseGraph built;
};

TEST(ClosureRefinement, RefinedClosuresAreNearerTheTruth) {
  const ClosureFixture f("refine");
  ASSERT_GT(f.built.edge_of_closure.size(), 5u);
  PoseGraph graph = f.built.graph;
  const std::vector<bool> inlier(graph.edges.size(), true);
  const ClosureRefinementStats stats =
      refine_loop_closures(graph, f.built, f.closures, inlier, f.manifest.robots, f.config());
  EXPECT_TRUE(stats.applied);
  EXPECT_GT(stats.refined, stats.attempted / 2);
  const auto [t_before, r_before] = f.closure_error_m_deg(f.built.graph);
  const auto [t_after, r_after] = f.closure_error_m_deg(graph);
  // The synthetic closures are 3 mm and 0.2 degrees off per axis; ICP on the two frames' depth
  // (Kinect-like noise) halves the rotation error at the 160 x 120 of this test (measured 0.33 ->
  // 0.17 degrees, 4.1 -> 3.7 mm rms; on the full dataset's 320 x 240 a third: 0.34 -> 0.105
  // degrees, 5.2 -> 3.5 mm, see ClosureRefinementConfig).
  EXPECT_LT(r_after, 0.7 * r_before) << r_before << " -> " << r_after << " degrees";
  EXPECT_LT(t_after, t_before) << t_before << " -> " << t_after << " m";
}

TEST(ClosureRefinement, RegistrationsThatDisagreeWithTheClosuresAreNotUsed) {
  // Every closure 4 cm off along its camera's x, against a stated noise of 5 mm: a systematic
  // disagreement between depth and poses such as 7-Scenes has (13 mm, 0.6 degrees). ICP
  // pulls each closure back by centimetres, far more than the noise allows on average (mean chi2
  // 9.4 at 3 cm), and the graph must be left as measured rather than mixed.
  ClosureFixture f("refine_disagree");
  Pose offset = Pose::Identity();
  offset.translation() = Eigen::Vector3d(0.04, 0.0, 0.0);
  for (NumberedClosure& c : f.closures) c.closure.T_ci_cj = c.closure.T_ci_cj * offset;
  f.rebuild();
  PoseGraph graph = f.built.graph;
  const std::vector<bool> inlier(graph.edges.size(), true);
  const ClosureRefinementConfig config = f.config();
  const ClosureRefinementStats stats =
      refine_loop_closures(graph, f.built, f.closures, inlier, f.manifest.robots, config);
  EXPECT_FALSE(stats.applied);
  EXPECT_GT(stats.mean_change_chi2, config.max_mean_change_chi2);
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    EXPECT_TRUE(graph.edges[e].measurement.isApprox(f.built.graph.edges[e].measurement, 0.0));
  }
}

TEST(ClosureRefinement, OutliersAreNotRefined) {
  const ClosureFixture f("refine_outliers");
  PoseGraph graph = f.built.graph;
  std::vector<bool> inlier(graph.edges.size(), true);
  for (std::size_t e : f.built.edge_of_closure) inlier[e] = false;
  const ClosureRefinementStats stats =
      refine_loop_closures(graph, f.built, f.closures, inlier, f.manifest.robots, f.config());
  EXPECT_EQ(stats.attempted, 0u);
  EXPECT_EQ(stats.refined, 0u);
}

TEST(PipelineEndToEnd, ExactOdometryAndClosuresGiveTheTrueTrajectories) {
  // Odometry without drift and closures without noise or outliers are all consistent with the
  // ground truth, so the optimum is the truth up to one rigid motion: any error left is a bug of
  // frame conventions (which camera a closure's T_ci_cj maps from), of stamp association or of the
  // correction between nodes. (This is the control that cleared them of the ~1 cm pose error seen
  // on the synthetic default; see docs/pipeline.md.)
  Progress::set_enabled(false);
  const test::TempDir dir = temp_dir("exact");
  synth::SynthOptions options = small_synthetic();
  options.drift = synth::DriftModel{0.0, 0.0, 0.0, 0.0};
  options.closures.translation_sigma_m = 0.0;
  options.closures.rotation_sigma_deg = 0.0;
  options.closures.outlier_ratio = 0.0;
  synth::generate_synthetic_dataset(dir / "data", options);
  PipelineConfig config = small_config();
  // Exact closures are left as they are: ICP on noisy depth would move them by its own error.
  config.closure_refinement.enabled = false;
  const RunSummary summary = run_pipeline(dir / "data", dir / "out", config);
  ASSERT_TRUE(summary.ate_after_rmse);
  EXPECT_EQ(summary.outliers, 0);
  // 0.1 mm: the trajectory files keep 9 decimals and the solver stops at its tolerances; a wrong
  // convention puts the robots centimetres to metres apart.
  EXPECT_LT(*summary.ate_after_rmse, 1e-4);
}

TEST(PipelineEndToEnd, SmallSyntheticRunImprovesAte) {
  Progress::set_enabled(false);
  const test::TempDir dir = temp_dir("e2e");
  synth::generate_synthetic_dataset(dir / "data", small_synthetic());
  const RunSummary summary = run_pipeline(dir / "data", dir / "out", small_config());
  ASSERT_TRUE(summary.ate_before_rmse && summary.ate_after_rmse);
  // The criterion on the full dataset is 0.3x; a 2 s recording drifts little, so here the
  // correction need only halve the error (measured ratio in docs/pipeline.md).
  EXPECT_LT(*summary.ate_after_rmse, 0.5 * *summary.ate_before_rmse);
  EXPECT_GT(summary.inliers, 0);
  for (const char* f : {"merged.ply", "pose_graph.g2o", "report.json", "config.yaml",
                        "loop_closures_inliers.txt", "trajectories/a.txt", "trajectories/b.txt"}) {
    EXPECT_TRUE(fs::exists(dir / "out" / f)) << f;
  }
  // OBJ and the per-robot meshes only when asked (output.obj, output.robot_meshes).
  for (const char* f : {"merged.obj", "robots"}) EXPECT_FALSE(fs::exists(dir / "out" / f)) << f;
  // The optimised trajectory reads back with one pose per depth frame.
  EXPECT_EQ(read_tum_trajectory(dir / "out" / "trajectories" / "a.txt").size(), 60u);
}

}  // namespace
