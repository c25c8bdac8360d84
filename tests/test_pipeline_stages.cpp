// Tests of the stages of `multimesh run` (pipeline/stages.h, report.h), each called alone on a
// small synthetic dataset made here, and of the one fusion loop that `map`, `run` and
// `--reintegrate` share.

#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/progress.h"
#include "multimesh/data/sequence.h"
#include "multimesh/pipeline/pipeline.h"
#include "multimesh/pipeline/report.h"
#include "multimesh/pipeline/stages.h"
#include "multimesh/synth/synthetic_dataset.h"
#include "small_synthetic.h"
#include "temp_dir.h"

namespace fs = std::filesystem;
using namespace mm;
using namespace mm::pipeline;
using json = nlohmann::json;

namespace {

PipelineConfig small_config() {
  PipelineConfig config;
  config.fusion.tsdf.voxel_size = 0.03;
  config.fusion.tsdf.truncation = 0.12;
  config.render.enabled = false;
  config.evaluation.groundtruth_fusion = false;
  config.evaluation.sample_spacing = 0.05;
  return config;
}

/// One small dataset for the whole suite (made once; each test reads it only).
class Stages : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    Progress::set_enabled(false);
    dir_ = new test::TempDir("stages");
    summary_ = synth::generate_synthetic_dataset(dir_->path() / "data", test::small_synthetic());
    // The stages at the dataset's own odometry: refining it is the front end's (FrontEnd tests).
    FrontEndConfig dataset_odometry;
    dataset_odometry.odometry = OdometrySource::kDataset;
    inputs_ = new RunInputs(load_run_inputs(dir_->path() / "data", dataset_odometry));
  }
  static void TearDownTestSuite() {
    delete inputs_;
    delete dir_;
  }
  static test::TempDir* dir_;
  static synth::SynthSummary summary_;
  static RunInputs* inputs_;
};
test::TempDir* Stages::dir_ = nullptr;
synth::SynthSummary Stages::summary_;
RunInputs* Stages::inputs_ = nullptr;

// Closed sub-maps are meshed in a task while the next one's frames are fused (fusion_loop.cpp):
// with two threads the task runs beside fusion, with one it runs when fusion waits for it. Both
// must give the sub-maps and the mesh that meshing each one in line gives: the same bits.
TEST_F(Stages, SubmapsMeshedBesideFusionAreTheOnesMeshedInLine) {
  const RobotInput& robot = inputs_->robots[0];
  FusionConfig config = small_config().fusion;
  config.submap_length = 0.3;  // several sub-maps on the small dataset's path
  const auto fuse_with = [&](int threads) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    return fuse_robot(robot.recording, robot.frames_odometry, config, "sub-maps");
  };
  const FusedMap one = fuse_with(1), two = fuse_with(2);
  ASSERT_GE(one.submaps.size(), 3u);
  ASSERT_EQ(two.submaps.size(), one.submaps.size());
  for (std::size_t k = 0; k < one.submaps.size(); ++k) {
    EXPECT_EQ(two.submaps[k].first_vertex, one.submaps[k].first_vertex) << k;
    EXPECT_EQ(two.submaps[k].end_triangle, one.submaps[k].end_triangle) << k;
    EXPECT_EQ(two.submaps[k].first_stamp, one.submaps[k].first_stamp) << k;
  }
  EXPECT_GT(one.mesh.num_triangles(), 1000u);
  EXPECT_TRUE(two.mesh.vertices == one.mesh.vertices);
  EXPECT_TRUE(two.mesh.triangles == one.mesh.triangles);
  EXPECT_TRUE(two.mesh.colors == one.mesh.colors);
  EXPECT_EQ(two.active_voxels, one.active_voxels);
}

// `run` streams each sub-map's mesh through a file of its own (fuse_robot with a folder): what a
// stage reads back is, to the bit, the sub-map that fusion holding them in memory makes, and a
// file that is not the sub-map fused (another run's, cut short) is refused by name.
TEST_F(Stages, StreamedSubmapsReadBackAsTheSubmapsHeldInMemory) {
  const RobotInput& robot = inputs_->robots[0];
  FusionConfig config = small_config().fusion;
  config.submap_length = 0.3;
  const FusedMap held = fuse_robot(robot.recording, robot.frames_odometry, config, "held");
  const fs::path folder = dir_->path() / "streamed_submaps";
  const FusedMap streamed =
      fuse_robot(robot.recording, robot.frames_odometry, config, "streamed", {}, folder);
  EXPECT_EQ(streamed.mesh.num_vertices(), 0u);  // nothing held
  ASSERT_GE(held.submaps.size(), 3u);
  ASSERT_EQ(streamed.submaps.size(), held.submaps.size());
  for (std::size_t k = 0; k < held.submaps.size(); ++k) {
    EXPECT_TRUE(fs::exists(submap_file(folder, k))) << k;
    const TriangleMesh a = submap_mesh(held, k), b = submap_mesh(streamed, k);
    EXPECT_TRUE(b.vertices == a.vertices) << k;
    EXPECT_TRUE(b.triangles == a.triangles) << k;
    EXPECT_TRUE(b.colors == a.colors) << k;
    EXPECT_TRUE(b.normals == a.normals) << k;
  }
  EXPECT_TRUE(whole_mesh(streamed).triangles == held.mesh.triangles);
  EXPECT_EQ(triangle_count(streamed), held.mesh.num_triangles());

  write_mesh(submap_file(folder, 1), submap_mesh(held, 2));
  try {
    submap_mesh(streamed, 1);
    ADD_FAILURE() << "a sub-map file of another size was read";
  } catch (const OutputError& e) {
    EXPECT_NE(std::string(e.what()).find("00001.ply"), std::string::npos) << e.what();
  }
}

TEST_F(Stages, LoadReadsEveryRobotAndTheClosuresWithTheirTruth) {
  ASSERT_EQ(inputs_->robots.size(), 2u);
  for (const RobotInput& r : inputs_->robots) {
    EXPECT_EQ(r.frames_odometry.size(), 60u) << r.recording.id;  // every depth frame has a pose
    EXPECT_TRUE(r.truth);
  }
  EXPECT_TRUE(inputs_->all_robots_have_truth());
  EXPECT_EQ(inputs_->closures.size(), summary_.inlier_closures + summary_.outlier_closures);
  ASSERT_EQ(inputs_->closure_truth.size(), inputs_->closures.size());
  EXPECT_EQ(
      std::size_t(std::count(inputs_->closure_truth.begin(), inputs_->closure_truth.end(), true)),
      summary_.inlier_closures);
}

TEST_F(Stages, MapRobotFusesEveryFrameAndKeyframesAreFusedFrames) {
  const RobotMap map = map_robot(inputs_->robots[0], small_config());
  EXPECT_EQ(map.fused.frames.fused, 60u);
  EXPECT_EQ(map.fused.frames.skipped(), 0u);
  EXPECT_GT(map.fused.mesh.num_triangles(), 1000u);
  ASSERT_GE(map.keyframe_stamps.size(), 2u);
  for (double s : map.keyframe_stamps) {
    EXPECT_TRUE(std::find(map.fused.fused_stamps.begin(), map.fused.fused_stamps.end(), s) !=
                map.fused.fused_stamps.end());
  }
}

// The references' fusion: every recording into one TSDF, one sub-map, the counts summed; a
// recording none of whose frames has a pose is refused by name with its own counts.
TEST_F(Stages, RecordingsFusedTogetherAreOneMapAndABadOneIsNamedWithItsOwnCounts) {
  const RobotInput& a = inputs_->robots[0];
  const RobotInput& b = inputs_->robots[1];
  const FusionConfig config = small_config().fusion;
  const FusedMap together =
      fuse_recordings({{&a.recording, &*a.truth}, {&b.recording, &*b.truth}}, config, "a+b");
  EXPECT_EQ(together.submaps.size(), 1u);
  EXPECT_EQ(together.frames.fused, 120u);  // 60 frames each
  EXPECT_EQ(together.frames.visited, 120u);
  EXPECT_GT(together.mesh.num_triangles(), 1000u);

  // Robot b's poses a minute after its recording: none of its 60 frames has one.
  std::vector<StampedPose> later;
  for (const StampedPose& p : b.truth->poses()) later.push_back({p.timestamp + 60.0, p.pose});
  const Trajectory elsewhere(later);
  std::string message;
  try {
    fuse_recordings({{&a.recording, &*a.truth}, {&b.recording, &elsewhere}}, config, "a+b");
  } catch (const InputError& e) {
    message = e.what();
  }
  EXPECT_NE(message.find("robot b: no frame could be used (60 visited: 60 without a pose"),
            std::string::npos)
      << message;
}

// The reference fusion at true poses rides along with the odometry fusion's reading of the
// frames (RidingFusion): the same mesh, to the bit, as fusing both recordings again at their true
// poses; and where it missed frames (a robot whose odometry lacks some), it says so.
TEST_F(Stages, AFusionRidingAlongIsTheFusionOfTheRecordingsReadAgain) {
  const RobotInput& a = inputs_->robots[0];
  const RobotInput& b = inputs_->robots[1];
  FusionConfig config = small_config().fusion;
  config.tsdf.integrate_color = false;
  const FusedMap again =
      fuse_recordings({{&a.recording, &*a.truth}, {&b.recording, &*b.truth}}, config, "again");

  RidingFusion rider(config);
  for (const RobotInput* robot : {&a, &b}) {
    rider.start(robot->recording, *robot->truth);
    fuse_robot(robot->recording, robot->frames_odometry, small_config().fusion, "odometry", {}, {},
               &rider);
  }
  ASSERT_TRUE(rider.complete());
  const FusedMap ridden = rider.finish();
  ASSERT_GT(again.mesh.num_triangles(), 1000u);
  EXPECT_TRUE(ridden.mesh.vertices == again.mesh.vertices);
  EXPECT_TRUE(ridden.mesh.triangles == again.mesh.triangles);
  EXPECT_TRUE(ridden.mesh.normals == again.mesh.normals);
  EXPECT_EQ(ridden.frames.fused, again.frames.fused);
  EXPECT_EQ(ridden.fused_stamps, again.fused_stamps);

  // Robot a's odometry ends 20 frames early: those frames are read by no odometry fusion.
  std::vector<StampedPose> shorter(a.frames_odometry.poses().begin(),
                                   a.frames_odometry.poses().end() - 20);
  RidingFusion missing(config);
  missing.start(a.recording, *a.truth);
  fuse_robot(a.recording, Trajectory(shorter), small_config().fusion, "shorter", {}, {}, &missing);
  EXPECT_FALSE(missing.complete());
}

/// The stages up to the back end, shared by the tests below.
struct BackEndRun {
  std::vector<RobotMap> maps;
  BackEndResult back_end;
  std::vector<RobotCorrection> corrections;
};

BackEndRun run_to_correction(const RunInputs& inputs) {
  BackEndRun r;
  const PipelineConfig config = small_config();
  for (const RobotInput& robot : inputs.robots) r.maps.push_back(map_robot(robot, config));
  StageTimes times;
  r.back_end = run_back_end(inputs, r.maps, config, times);
  for (std::size_t i = 0; i < inputs.robots.size(); ++i) {
    r.corrections.push_back(correct_robot(inputs.robots[i], r.maps[i], r.back_end, config));
  }
  return r;
}

/// The Stages suite's run, made once.
const BackEndRun& back_end_run(const RunInputs& inputs) {
  static const BackEndRun run = run_to_correction(inputs);
  return run;
}

TEST_F(Stages, BackEndRejectsEveryOutlierAndKeepsTheTrueClosures) {
  const BackEndRun& run = back_end_run(*inputs_);
  const GraphRecord g = graph_record(*inputs_, run.back_end);
  ASSERT_TRUE(g.truth);
  EXPECT_EQ(g.truth->outliers_kept, 0);
  EXPECT_GT(g.truth->outliers_rejected, 0);
  // Measured: every true closure kept on this set (recall 1).
  EXPECT_GE(g.truth->recall(), 0.95);
  EXPECT_EQ(g.inliers + g.outliers, int(g.closures_used));
  EXPECT_EQ(run.back_end.inlier_closures(inputs_->closures).size(), std::size_t(g.inliers));
}

TEST_F(Stages, CorrectionMovesEveryFrameAndKeepsTheMeshTopology) {
  const BackEndRun& run = back_end_run(*inputs_);
  for (std::size_t r = 0; r < inputs_->robots.size(); ++r) {
    const RobotCorrection& c = run.corrections[r];
    const FusedMap& fused = run.maps[r].fused;
    EXPECT_EQ(c.frames_corrected.size(), inputs_->robots[r].frames_odometry.size());
    const TriangleMesh deformed = deformed_mesh(fused, c.deformation);
    EXPECT_EQ(deformed.num_vertices(), fused.mesh.num_vertices());
    EXPECT_EQ(deformed.triangles, fused.mesh.triangles);
    // Each sub-map moved alone is the same as its part of the whole mesh moved, to the bit.
    ASSERT_EQ(c.deformation.graphs.size(), fused.submaps.size());
    FusedMap moved = fused;
    moved.mesh = deformed;
    for (std::size_t k = 0; k < fused.submaps.size(); ++k) {
      EXPECT_EQ(deformed_submap(fused, c.deformation, k).vertices, submap_mesh(moved, k).vertices);
    }
  }
  // The deformation moved robot b's mesh (its frame differs from the world frame by the robust
  // placement and its drift): its vertices are not where they were in its odometry frame.
  const TriangleMesh& before = run.maps[1].fused.mesh;
  const TriangleMesh after = deformed_mesh(run.maps[1].fused, run.corrections[1].deformation);
  double moved = 0;
  for (std::size_t v = 0; v < before.num_vertices(); ++v) {
    moved += (after.vertices[v] - before.vertices[v]).norm();
  }
  EXPECT_GT(moved / double(before.num_vertices()), 0.01);  // metres, mean over vertices
}

TEST_F(Stages, TheMapBeforeCorrectionIsTheMergeOfTheSubmapsWhereTheyLie) {
  // uncorrected_map is merge_corrected_maps' procedure with the odometry poses and no deformation,
  // at twice the merged map's voxel: the same mesh to the bit as merging a "correction" that
  // changes nothing at that voxel.
  const BackEndRun& run = back_end_run(*inputs_);
  const PipelineConfig config = small_config();
  const RobotInput& robot = inputs_->robots[1];
  const TriangleMesh before = uncorrected_map(robot, run.maps[1], config);
  std::vector<RobotCorrection> unchanged(inputs_->robots.size());
  unchanged[1].frames_corrected = robot.frames_odometry;  // no deformation graphs: as fused
  PipelineConfig coarse = config;
  coarse.merge.voxel_size = 2 * config.fusion.tsdf.voxel_size;
  const TriangleMesh merged = merge_corrected_maps(*inputs_, run.maps, unchanged, {1}, coarse);
  ASSERT_GT(before.num_triangles(), 1000u);
  EXPECT_EQ(before.vertices, merged.vertices);
  EXPECT_EQ(before.triangles, merged.triangles);
  EXPECT_EQ(before.colors, merged.colors);
  // One sheet per surface instead of one per sub-map that saw it: fewer triangles than the
  // concatenated sub-maps (measured 128,040 against 264,970 at 3 cm).
  EXPECT_LT(double(before.num_triangles()), 0.6 * double(triangle_count(run.maps[1].fused)));
}

/// A flat wall z = `depth` over x in [x0, x1], y in [-0.5, 0.5], 1 cm grid, facing the origin
/// (triangles wound counter-clockwise seen from -z), all of one colour.
TriangleMesh wall(double x0, double x1, double depth, const Rgb8& color) {
  TriangleMesh mesh;
  const int nx = static_cast<int>(std::lround((x1 - x0) / 0.01)) + 1, ny = 101;
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      mesh.vertices.emplace_back(x0 + 0.01 * i, -0.5 + 0.01 * j, depth);
      mesh.colors.push_back(color);
    }
  }
  for (int j = 0; j + 1 < ny; ++j) {
    for (int i = 0; i + 1 < nx; ++i) {
      const int v = j * nx + i;
      mesh.triangles.emplace_back(v, v + nx, v + 1);
      mesh.triangles.emplace_back(v + 1, v + nx, v + nx + 1);
    }
  }
  return mesh;
}

/// A robot whose one sub-map is `corrected`, seen from five poses 2 m in front of it.
void add_wall_robot(const std::string& id, const TriangleMesh& corrected, double x_centre,
                    RunInputs& inputs, std::vector<RobotMap>& maps,
                    std::vector<RobotCorrection>& corrections) {
  RobotInput robot;
  robot.recording.id = id;
  robot.recording.camera = PinholeCamera{160, 120, 131.25, 131.25, 79.5, 59.5, 5000.0};
  inputs.robots.push_back(robot);
  RobotMap map;
  map.fused.mesh = corrected;
  map.fused.submaps.push_back(
      {0.0, 4.0, 0, corrected.num_vertices(), 0, corrected.num_triangles()});
  maps.push_back(map);
  RobotCorrection correction;  // no deformation graphs: the sub-map stays as it is
  std::vector<StampedPose> poses;
  for (int k = 0; k < 5; ++k) {
    Pose pose = Pose::Identity();
    pose.translation() = Eigen::Vector3d(x_centre + 0.05 * (k - 2), 0, 0);
    poses.push_back({double(k), pose});
  }
  correction.frames_corrected = Trajectory(poses);
  corrections.push_back(correction);
}

TEST(Merge, TwoOverlappingCopiesOfAWallBecomeOneSheetKeepingRobotAndColour) {
  Progress::set_enabled(false);
  // Robot a's wall at 2 m; robot b's overlaps it on x in [-0.2, 0.2] and was 2 cm off in its
  // odometry frame, which the correction took to 1 cm: two sheets 1 cm apart before the merge.
  RunInputs inputs;
  std::vector<RobotMap> maps;
  std::vector<RobotCorrection> corrections;
  const Rgb8 red(220, 30, 30), blue(30, 30, 220);
  add_wall_robot("a", wall(-0.8, 0.2, 2.00, red), -0.3, inputs, maps, corrections);
  add_wall_robot("b", wall(-0.2, 0.8, 2.01, blue), 0.3, inputs, maps, corrections);
  PipelineConfig config;  // 1 cm voxels, 4 cm truncation
  config.merge.view_every = 1;
  const TriangleMesh merged = merge_corrected_maps(inputs, maps, corrections, {0, 1}, config);
  ASSERT_GT(merged.num_triangles(), 10000u);
  ASSERT_EQ(merged.robot_ids.size(), merged.num_vertices());
  ASSERT_EQ(merged.colors.size(), merged.num_vertices());

  // One sheet: in every 3 cm column along the normal (z) of the overlap, the merged vertices span
  // at most 4 mm in z (two sheets would span 1 cm), and they lie between the two copies.
  std::map<std::pair<int, int>, std::pair<float, float>> z_range;
  std::size_t in_overlap = 0;
  for (std::size_t v = 0; v < merged.num_vertices(); ++v) {
    const Eigen::Vector3f& p = merged.vertices[v];
    if (std::abs(p.x()) > 0.15f || std::abs(p.y()) > 0.4f) continue;
    ++in_overlap;
    EXPECT_NEAR(p.z(), 2.005, 0.004) << "vertex " << v;
    const std::pair<int, int> column(int(std::floor(p.x() / 0.03)), int(std::floor(p.y() / 0.03)));
    auto [it, added] = z_range.try_emplace(column, p.z(), p.z());
    it->second = {std::min(it->second.first, p.z()), std::max(it->second.second, p.z())};
  }
  ASSERT_GT(in_overlap, 1000u);
  for (const auto& [column, range] : z_range) EXPECT_LT(range.second - range.first, 0.004f);

  // Robot id and colour survive where only one robot saw the wall (|x| > 0.3 m).
  std::size_t checked = 0;
  for (std::size_t v = 0; v < merged.num_vertices(); ++v) {
    const Eigen::Vector3f& p = merged.vertices[v];
    if (std::abs(p.x()) < 0.3f || std::abs(p.y()) > 0.4f) continue;
    const bool of_a = p.x() < 0;
    EXPECT_EQ(merged.robot_ids[v], of_a ? 0 : 1);
    const Rgb8 expected = of_a ? red : blue;
    EXPECT_LE((merged.colors[v].cast<int>() - expected.cast<int>()).cwiseAbs().maxCoeff(), 8);
    ++checked;
  }
  EXPECT_GT(checked, 1000u);
}

TEST_F(Stages, ARobotThatMeetsNoOtherIsLeftOutOfTheMergedMapByName) {
  // The same two robots with every inter-robot closure taken away: b never meets a.
  RunInputs apart = *inputs_;
  apart.closures.clear();
  apart.closure_truth.clear();
  for (const NumberedClosure& c : inputs_->closures) {
    if (c.closure.robot_i == c.closure.robot_j) apart.closures.push_back(c);
  }
  ASSERT_FALSE(apart.closures.empty());
  const BackEndRun run = run_to_correction(apart);
  using Groups = std::vector<std::vector<std::size_t>>;
  EXPECT_EQ(map_groups(apart, run.back_end), (Groups{{0}}));
  EXPECT_EQ(map_groups(*inputs_, back_end_run(*inputs_).back_end), (Groups{{0, 1}}));
  MergedMaps merged;
  merged.groups = {{0}};
  merged.meshes = {merge_corrected_maps(apart, run.maps, run.corrections, {0}, small_config())};
  merged.lone[1] = merge_corrected_maps(apart, run.maps, run.corrections, {1}, small_config());
  std::vector<TriangleMesh> uncorrected;
  for (std::size_t r = 0; r < 2; ++r) {
    uncorrected.push_back(uncorrected_map(apart.robots[r], run.maps[r], small_config()));
  }
  ASSERT_GT(merged.meshes[0].num_vertices(), 1000u);
  for (std::uint16_t id : merged.meshes[0].robot_ids) ASSERT_EQ(id, 0);

  // b is judged in its own frame, never against a's: seen from its corrected poses its own map
  // lies where its depth does (a's merged map from there would be off by the frame b never got),
  // and its trajectory is aligned to the truth alone, a's jointly with the merged map's robots.
  RenderConfig render;
  render.images_per_robot = 1;
  render.overview_width = 64;
  render.overview_height = 48;
  render.overview_views = 0;
  const test::TempDir out("stages_apart");
  const RenderResult rendered =
      render_run(apart, uncorrected, run.corrections, merged, nullptr, render, out.path());
  // Measured: median 4.4 mm (a) and 4.6 mm (b), 99.0 % and 97.8 % within 3 cm; ATE 13.1 and
  // 15.4 mm.
  for (const char* id : {"a", "b"}) {
    const ResidualFigures& after = rendered.consistency.after.at(id);
    ASSERT_GT(after.pixels, 10000u) << id;
    EXPECT_LT(after.median_abs_residual_m, 0.01) << id;
    EXPECT_GT(after.inlier_ratio_3cm, 0.9) << id;
  }
  const TrajectoryEvaluation e = evaluate_trajectories(apart, run.corrections, merged.groups);
  EXPECT_LT(e.after_per_robot.at("b").rmse, 0.02);
  EXPECT_LT(e.ate_after.rmse, 0.02);
}

/// `inputs` with two more robots, c and d: copies of a and b (the same recordings under new ids)
/// whose closures join c to d only, so that {a, b} and {c, d} never meet.
RunInputs with_a_second_group(const RunInputs& inputs) {
  RunInputs doubled = inputs;
  const std::map<std::string, std::string> copy_of = {{"a", "c"}, {"b", "d"}};
  for (const RobotInput& robot : inputs.robots) {
    doubled.robots.push_back(robot);
    doubled.robots.back().recording.id = copy_of.at(robot.recording.id);
    doubled.manifest.robots.push_back(doubled.robots.back().recording);
  }
  for (std::size_t c = 0; c < inputs.closures.size(); ++c) {
    NumberedClosure copy = inputs.closures[c];
    copy.closure.robot_i = copy_of.at(copy.closure.robot_i);
    copy.closure.robot_j = copy_of.at(copy.closure.robot_j);
    doubled.closures.push_back(copy);
    if (!inputs.closure_truth.empty()) doubled.closure_truth.push_back(inputs.closure_truth[c]);
  }
  return doubled;
}

TEST_F(Stages, TwoGroupsThatNeverMeetGetAMergedMapEach) {
  const RunInputs doubled = with_a_second_group(*inputs_);
  const BackEndRun run = run_to_correction(doubled);
  const std::vector<std::vector<std::size_t>> groups = map_groups(doubled, run.back_end);
  ASSERT_EQ(groups, (std::vector<std::vector<std::size_t>>{{0, 1}, {2, 3}}));
  EXPECT_EQ(merged_map_name(doubled, groups, 0), "merged");
  EXPECT_EQ(merged_map_name(doubled, groups, 1), "merged_c");
  EXPECT_EQ(run.back_end.alignment.group_root.at("d"), "c");
  // c and d are a and b again, so each group's map, in its root's frame, is the first one's: the
  // same vertex count within 0.1 % and the same bounding box within 1 mm (measured: 86746 vertices
  // each, boxes equal to the float).
  const PipelineConfig config = small_config();
  const TriangleMesh first =
      merge_corrected_maps(doubled, run.maps, run.corrections, groups[0], config);
  const TriangleMesh second =
      merge_corrected_maps(doubled, run.maps, run.corrections, groups[1], config);
  ASSERT_GT(first.num_vertices(), 1000u);
  EXPECT_NEAR(double(second.num_vertices()), double(first.num_vertices()),
              0.001 * first.num_vertices());
  const auto box = [](const TriangleMesh& m) {
    Eigen::AlignedBox3f b;
    for (const Eigen::Vector3f& v : m.vertices) b.extend(v);
    return b;
  };
  EXPECT_LT((box(second).min() - box(first).min()).norm(), 0.001);
  EXPECT_LT((box(second).max() - box(first).max()).norm(), 0.001);
  for (std::uint16_t id : second.robot_ids) ASSERT_TRUE(id == 2 || id == 3);
  // Each group is aligned to the truth on its own: c as close as a (measured 10.0 mm each; a
  // joint alignment of both groups would put c metres off).
  const TrajectoryEvaluation e = evaluate_trajectories(doubled, run.corrections, groups);
  for (const char* id : {"a", "b", "c", "d"}) EXPECT_LT(e.after_per_robot.at(id).rmse, 0.02) << id;
  EXPECT_NEAR(e.after_per_robot.at("c").rmse, e.after_per_robot.at("a").rmse, 0.0002);
}

TEST_F(Stages, EvaluationOfTheTruthMovedRigidlyIsZeroAndFindsTheMotion) {
  // Corrections whose trajectories are the truth moved by one rigid motion M: the joint ATE is 0
  // and its alignment is M^-1; the odometry's ATE is that of the dataset's drift (not 0).
  Pose M = Pose::Identity();
  M.linear() = Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
  M.translation() = Eigen::Vector3d(1.5, -2.0, 0.25);
  std::vector<RobotCorrection> corrections(inputs_->robots.size());
  for (std::size_t r = 0; r < inputs_->robots.size(); ++r) {
    std::vector<StampedPose> moved;
    for (const StampedPose& p : inputs_->robots[r].truth->poses()) {
      moved.push_back({p.timestamp, M * p.pose});
    }
    corrections[r].frames_corrected = Trajectory(std::move(moved));
  }
  const TrajectoryEvaluation e = evaluate_trajectories(*inputs_, corrections, {{0, 1}});
  EXPECT_LT(e.ate_after.rmse, 1e-9);
  EXPECT_TRUE((e.joint_alignment * M).isApprox(Pose::Identity(), 1e-9));
  EXPECT_GT(e.ate_before_rmse, 1e-3);
  EXPECT_EQ(e.after_per_robot.size(), 2u);
}

/// The same dataset read raw: odometry tracked and closures detected from its own images.
FrontEndConfig raw_front_end() {
  FrontEndConfig f;
  f.odometry = OdometrySource::kRgbd;
  f.loop_closures = ClosureSource::kDetect;
  return f;
}

TEST_F(Stages, LoadLeavesOdometryToTheFrontEndAndNeverUsesTheTruth) {
  const RunInputs raw = load_run_inputs(dir_->path() / "data", raw_front_end());
  for (const RobotInput& r : raw.robots) {
    EXPECT_TRUE(needs_tracking(r)) << r.recording.id;
    EXPECT_TRUE(r.frames_odometry.empty());
    EXPECT_TRUE(r.truth);  // read, for the evaluation
  }
  EXPECT_TRUE(raw.closures.empty());
  EXPECT_TRUE(needs_detection(raw, raw_front_end()));
  // "dataset" on a robot without odometry is an error naming it.
  const fs::path yaml = dir_->path() / "no_odometry" / "dataset.yaml";
  fs::create_directories(yaml.parent_path());
  std::ifstream in(dir_->path() / "data" / "dataset.yaml");
  std::ofstream out(yaml);
  for (std::string line; std::getline(in, line);) {
    if (line.find("odometry:") != std::string::npos) continue;
    for (const std::string key : {"sequence: ", "groundtruth: ", "loop_closures: ", "mesh: "}) {
      const std::size_t at = line.find(key);
      if (at != std::string::npos) line.insert(at + key.size(), (dir_->path() / "data/").string());
    }
    out << line << "\n";
  }
  out.close();
  FrontEndConfig dataset_only;
  dataset_only.odometry = OdometrySource::kDataset;
  try {
    load_run_inputs(yaml, dataset_only);
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("robot 'a' has no odometry"), std::string::npos)
        << e.what();
  }
  // auto tracks it instead.
  EXPECT_TRUE(needs_tracking(load_run_inputs(yaml, FrontEndConfig{}).robots[0]));
}

TEST_F(Stages, AutoLeavesTheDatasetsOdometryToBeRefinedAsAPrior) {
  const RunInputs in = load_run_inputs(dir_->path() / "data");
  for (const RobotInput& r : in.robots) {
    EXPECT_TRUE(needs_tracking(r)) << r.recording.id;
    ASSERT_TRUE(r.prior_odometry);
    EXPECT_EQ(r.prior_odometry->size(), 60u);
  }
}

/// The tracked odometry of every robot against its truth.
void expect_tracked(const RunInputs& in) {
  for (const RobotInput& r : in.robots) {
    EXPECT_EQ(r.odometry_source, "rgbd");
    EXPECT_EQ(r.frames_odometry.size(), 300u) << r.recording.id;
    ASSERT_TRUE(r.tracking);
    EXPECT_EQ(r.tracking->failures, 0u) << r.recording.id;
    EXPECT_TRUE(r.segment_starts.empty());
    // Each robot aligned alone, over its 10 s and about 7 m: measured 4.2 mm.
    const MatchedPositions m = match_positions(r.frames_odometry, *r.truth);
    EXPECT_LT(ate(m, align_rigid(m)).rmse, 0.02) << r.recording.id;  // metres
  }
}

/// The detected closures against the truth: all within 5 cm and 3 degrees (measured 50 of 50).
void expect_true_closures(const RunInputs& in) {
  ASSERT_TRUE(in.detection);
  EXPECT_EQ(in.closures_source, "detect");
  EXPECT_EQ(in.detected_closures.size(), in.closures.size());
  const std::vector<bool> correct = judge_closures_by_truth(in);
  std::size_t inter_robot = 0, right = 0;
  for (std::size_t c = 0; c < in.closures.size(); ++c) {
    right += correct[c];
    EXPECT_TRUE(in.closures[c].information);
    EXPECT_EQ(in.closures[c].line, 0u);
    inter_robot += in.closures[c].closure.robot_i != in.closures[c].closure.robot_j;
  }
  EXPECT_GT(inter_robot, 10u);
  EXPECT_GE(double(right), 0.95 * double(in.closures.size()))
      << right << " of " << in.closures.size();
}

// Two robots of the synthetic room at its default pace (300 frames: 2.4 cm and 3.5 degrees a
// frame at 30 Hz; the stages' 60-frame set covers the same path at 5 times that, faster than a
// camera is carried) at 320 x 240, read raw: odometry and closures from the images alone.
TEST(FrontEnd, TracksDetectsAndPlacesTheRobotsFromTheirImagesAlone) {
  Progress::set_enabled(false);
  const test::TempDir dir("front_end");
  synth::SynthOptions options;
  options.robots = 2;
  options.seed = 3;
  synth::generate_synthetic_dataset(dir.path() / "data", options);
  RunInputs in = load_run_inputs(dir.path() / "data", raw_front_end());
  for (RobotInput& r : in.robots) use_tracked_odometry(r, track_robot(r, raw_front_end()));
  expect_tracked(in);
  std::vector<loops::RobotKeyframes> keyframes;
  for (const RobotInput& r : in.robots) keyframes.push_back(robot_keyframes(r, raw_front_end()));
  add_detected_closures(in, loops::detect_loop_closures(keyframes, raw_front_end().detection));
  expect_true_closures(in);

  in.closure_truth = judge_closures_by_truth(in);
  const BackEndRun run = run_to_correction(in);
  const GraphRecord g = graph_record(in, run.back_end);
  ASSERT_TRUE(g.truth);
  EXPECT_EQ(g.truth->outliers_kept, 0);
  EXPECT_GT(g.inliers, 10);  // measured 50 of 50 kept
  // Both robots in one frame, within the 1 cm the front end is held to: measured 6.6 mm.
  const std::vector<std::vector<std::size_t>> groups = map_groups(in, run.back_end);
  ASSERT_EQ(groups, (std::vector<std::vector<std::size_t>>{{0, 1}}));
  const TrajectoryEvaluation e = evaluate_trajectories(in, run.corrections, groups);
  EXPECT_LT(e.ate_after.rmse, 0.01);
}

// One robot of the synthetic room with its drifting odometry and three dropouts of 1-10 frames,
// at the defaults (auto: the dataset's odometry refined by the images). The refined trajectory
// keeps the dataset's frame, has no break left to closures (the prior places the frames the images
// cannot track), and is closer to the truth than the prior: the images' registration is finer
// than the synthetic odometry's drift.
TEST(FrontEnd, RefinesTheDatasetsOdometryAndPlacesItsDropoutsByIt) {
  Progress::set_enabled(false);
  const test::TempDir dir("front_end_refine");
  synth::SynthOptions options;
  options.robots = 1;
  options.frames = 200;
  options.seed = 17;
  options.faults.dropout_places = 3;
  synth::generate_synthetic_dataset(dir.path() / "data", options);
  RunInputs in = load_run_inputs(dir.path() / "data");
  RobotInput& r = in.robots[0];
  ASSERT_TRUE(r.prior_odometry);
  const Trajectory prior = *r.prior_odometry;
  use_tracked_odometry(r, track_robot(r, FrontEndConfig{}));
  EXPECT_EQ(r.odometry_source, "refined");
  ASSERT_TRUE(r.tracking);
  EXPECT_EQ(r.tracking->segments.size(), 1u);
  EXPECT_TRUE(r.segment_starts.empty());
  ASSERT_EQ(r.tracking->breaks.size(), 3u);
  for (const TrackingBreak& b : r.tracking->breaks) {
    EXPECT_TRUE(b.bridged);
    EXPECT_EQ(b.how, "odometry_prior");
  }
  // Every depth frame has a pose, the first the prior's own.
  EXPECT_EQ(r.frames_odometry.size(), 200u);
  EXPECT_LT((r.odometry.poses().front().pose.translation() -
             prior.at(r.odometry.poses().front().timestamp)->translation())
                .norm(),
            1e-12);
  const MatchedPositions refined = match_positions(r.frames_odometry, *r.truth);
  const MatchedPositions given =
      match_positions(poses_at_depth_stamps(r.recording, prior), *r.truth);
  const double refined_ate = ate(refined, align_rigid(refined)).rmse;
  const double given_ate = ate(given, align_rigid(given)).rmse;
  EXPECT_LT(refined_ate, 0.5 * given_ate) << refined_ate << " m against " << given_ate << " m";
}

TEST(Report, WritesAHandMadeRecordFieldByField) {
  RunRecord record;
  record.dataset = "/data/dataset.yaml";
  record.name = "hand made";
  RobotRecord robot;
  robot.id = "a";
  robot.key_character = 'a';
  robot.frames.fused = 10;
  robot.frames.no_pose = 2;
  robot.frames.unreadable = 1;
  record.robots.push_back(robot);
  record.graph.closures_used = 5;
  record.graph.inliers = 4;
  record.graph.outliers = 1;
  record.graph.truth = ClosureTruthCounts{3, 1, 0, 1};
  TrajectoryEvaluation t;
  t.ate_before_rmse = 0.05;
  t.ate_after.rmse = 0.005;
  t.before_per_robot["a"] = AteFigures{0.05, 0.04, 0.1, 10};
  t.after_per_robot["a"] = AteFigures{0.005, 0.004, 0.01, 10};
  record.trajectories = t;
  record.seconds = {{"fusion", 1.5}, {"odometry", 2.0}, {"total", 4.0}};
  record.robots[0].odometry_source = "rgbd";
  record.graph.closures_source = "detect";
  record.graph.closures_detected = 5;
  const json report = json::parse(report_json(record));
  EXPECT_EQ(report["robots"][0]["odometry_source"], "rgbd");
  EXPECT_EQ(report["pose_graph"]["loop_closures_source"], "detect");
  EXPECT_EQ(report["name"], "hand made");
  EXPECT_EQ(report["robots"][0]["frames_fused"], 10);
  EXPECT_EQ(report["robots"][0]["frames_skipped"], 3);
  EXPECT_EQ(report["robots"][0]["frames_skipped_by_reason"]["unreadable"], 1);
  EXPECT_EQ(report["pose_graph"]["closure_truth"]["precision"], 0.75);
  EXPECT_DOUBLE_EQ(report["evaluation"]["ate_after_over_before"].get<double>(), 0.1);
  EXPECT_EQ(report["evaluation"]["per_robot"]["a"]["ate_after_joint_alignment"]["pairs"], 10);
  EXPECT_EQ(report["seconds"]["total"], 4.0);
  EXPECT_FALSE(report["evaluation"].contains("mesh_after"));
  const std::string line = summary_line(record);
  EXPECT_NE(line.find("1 robots, 5 closures (4 kept, 1 rejected) of 5 detected, odometry tracked "
                      "for 1 robots"),
            std::string::npos)
      << line;
  EXPECT_NE(line.find("slowest: odometry (2.0 s)"), std::string::npos) << line;
  EXPECT_NE(line.find("ATE 0.050 -> 0.005 m"), std::string::npos) << line;
  EXPECT_NE(line.find("total 4.0"), std::string::npos) << line;
}

// ------------------------------------------------------------------------ the fusion loop

/// A one-robot dataset with three bad frames: 10 (depth PNG is not a PNG), 20 (colour image of
/// another size), 30 (no pose: the odometry has a gap there).
fs::path dataset_with_bad_frames(const test::TempDir& dir) {
  synth::SynthOptions options = test::small_synthetic();
  options.robots = 1;
  options.frames = 40;
  synth::generate_synthetic_dataset(dir / "data", options);
  const DatasetManifest manifest = load_dataset(dir / "data");
  const RobotRecording& robot = manifest.robots[0];
  const std::vector<ImageEntry> depth = read_image_list(robot.sequence_dir / "depth.txt");
  const std::vector<ImageEntry> color = read_image_list(robot.sequence_dir / "rgb.txt");
  std::ofstream(robot.sequence_dir / depth[10].relative_path) << "not a png";
  write_color_png(robot.sequence_dir / color[20].relative_path, ColorImage(40, 30));
  // A gap of more than 0.5 s around frame 30 (30 Hz): drop the odometry entries in it.
  Trajectory odometry = read_tum_trajectory(*robot.odometry);
  std::vector<StampedPose> kept;
  for (const StampedPose& p : odometry.poses()) {
    if (std::abs(p.timestamp - depth[30].timestamp) > 0.3) kept.push_back(p);
  }
  write_tum_trajectory(*robot.odometry, Trajectory(kept));
  return dir / "data";
}

TEST(FusionLoop, CountsEachKindOfBadFrameAndFusesTheRest) {
  Progress::set_enabled(false);
  const test::TempDir dir("fusion_loop_bad");
  const DatasetManifest manifest = load_dataset(dataset_with_bad_frames(dir));
  const RobotRecording& robot = manifest.robots[0];
  Trajectory odometry = read_tum_trajectory(*robot.odometry);
  // A non-finite pose cannot come from a file (the reader rejects it), but can from a tracker.
  const std::vector<ImageEntry> depth = read_image_list(robot.sequence_dir / "depth.txt");
  for (StampedPose& p : odometry.poses()) {
    if (std::abs(p.timestamp - depth[5].timestamp) < 0.02) {
      p.pose.translation().x() = std::numeric_limits<double>::quiet_NaN();
    }
  }
  FusionConfig config = small_config().fusion;
  config.submap_length = 0;
  const FusedMap map = fuse_robot(robot, odometry, config, "bad frames");
  const FrameCounts& f = map.frames;
  EXPECT_EQ(f.visited, 40u);
  EXPECT_EQ(f.unreadable, 1u);
  EXPECT_EQ(f.without_color, 1u);
  // The 0.6 s without odometry entries around frame 30 (plus the half-step to the nearest kept
  // entry on each side) holds 19 of the 30 Hz frames; only frame 5 sits on the NaN entry.
  EXPECT_EQ(f.no_pose, 19u);
  EXPECT_EQ(f.non_finite_pose, 1u);
  EXPECT_EQ(f.fused, 19u);
  EXPECT_EQ(f.fused + f.skipped(), f.visited);
  EXPECT_GT(map.mesh.num_triangles(), 0u);
}

#ifdef MM_MULTIMESH_BIN
/// `map` and `run` read the same dataset through the same loop: the same frames skipped.
TEST(FusionLoop, MapAndRunSkipTheSameFrames) {
  Progress::set_enabled(false);
  const test::TempDir dir("fusion_loop_map_run");
  const fs::path data = dataset_with_bad_frames(dir);
  const std::string map_command = std::string(MM_MULTIMESH_BIN) + " map " + data.string() + " -o " +
                                  (dir / "map").string() +
                                  " --poses odometry --voxel 0.03 --trunc 0.12 > /dev/null 2>&1";
  ASSERT_EQ(std::system(map_command.c_str()), 0) << map_command;
  const json map_stats = json::parse(std::ifstream(dir / "map" / "stats.json"));
  PipelineConfig config = small_config();
  config.closure_refinement.enabled = false;
  // The poses `map` fused at: refined ones would also place the frames the dataset has no pose
  // for.
  config.frontend.odometry = OdometrySource::kDataset;
  run_pipeline(data, dir / "run", config);
  const json report = json::parse(std::ifstream(dir / "run" / "report.json"));
  const json& robot = report["robots"][0];
  const json& by_reason = robot["frames_skipped_by_reason"];
  const json& map_robot_stats = map_stats["robots"]["a"];
  EXPECT_EQ(robot["frames_fused"], map_robot_stats["frames_integrated"]);
  EXPECT_EQ(robot["frames_skipped"], map_robot_stats["frames_skipped"]);
  EXPECT_EQ(by_reason["unreadable"], map_robot_stats["frames_unreadable"]);
  EXPECT_EQ(by_reason["no_pose"], map_robot_stats["frames_without_pose"]);
  EXPECT_EQ(robot["frames_without_color"], map_robot_stats["frames_without_color"]);
  EXPECT_EQ(by_reason["unreadable"], 1);
  EXPECT_EQ(robot["frames_without_color"], 1);
}
#endif

}  // namespace
