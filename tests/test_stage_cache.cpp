// Tests of the stage cache of `run --resume` (pipeline/src/stage_cache.h): keys that change
// exactly when a stage's inputs do, stored results that read back bit for bit, stored files that
// are not trusted when they do not match, and a resumed run whose outputs equal a full run's.

#include <gtest/gtest.h>

#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>

#include "multimesh/data/io.h"
#include "multimesh/data/progress.h"
#include "multimesh/pipeline/pipeline.h"
#include "multimesh/synth/synthetic_dataset.h"
#include "small_synthetic.h"
#include "stage_cache.h"
#include "temp_dir.h"

namespace fs = std::filesystem;
using namespace mm;
using namespace mm::pipeline;

namespace {

void write_text(const fs::path& file, const std::string& text) {
  std::ofstream out(file, std::ios::binary);
  out << text;
}

std::string read_bytes(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

/// A recording of two listed depth "images" (their bytes are all the fingerprint reads).
RobotRecording tiny_recording(const fs::path& dir) {
  fs::create_directories(dir / "depth");
  write_text(dir / "depth.txt", "0.0 depth/0.png\n0.1 depth/1.png\n");
  write_text(dir / "depth" / "0.png", "first");
  write_text(dir / "depth" / "1.png", "second");
  RobotRecording robot;
  robot.id = "a";
  robot.camera = PinholeCamera{4, 3, 2.0, 2.0, 1.5, 1.0, 1000.0};
  robot.sequence_dir = dir;
  return robot;
}

/// Values that print the same at 6 digits but differ in their last bits.
Pose awkward_pose(double t) {
  Pose p = Pose::Identity();
  p.linear() = Eigen::AngleAxisd(0.1 + t / 3.0, Eigen::Vector3d(1, 2, 3).normalized()).matrix();
  p.translation() = Eigen::Vector3d(1.0 / 3.0, t / 7.0, -2.0 / 11.0);
  return p;
}

FusedMap small_fused_map() {
  FusedMap map;
  map.mesh.vertices = {{0.1f, 0.2f, 1.0f / 3.0f}, {1, 0, 0}, {0, 1, 0}, {1, 1, 1e-7f}};
  map.mesh.normals = {{0, 0, 1}, {0, 0.6f, 0.8f}, {1, 0, 0}, {0, 1, 0}};
  map.mesh.colors = {Rgb8(1, 2, 3), Rgb8(250, 0, 7), Rgb8(9, 9, 9), Rgb8(0, 0, 0)};
  map.mesh.triangles = {{0, 1, 2}, {0, 2, 3}};
  map.submaps = {{0.0, 1.0 / 3.0, 0, 3, 0, 1}, {0.4, 0.5, 3, 4, 1, 2}};
  map.fused_stamps = {0.0, 0.1, 1.0 / 3.0, 0.4, 0.5};
  map.frames.visited = 6;
  map.frames.fused = 5;
  map.frames.no_depth_in_range = 1;
  map.active_voxels = 1234;
  map.blocks = 7;
  map.memory_bytes = 99999;
  map.integrate_seconds = 0.123456789;
  return map;
}

void expect_same_meshes(const TriangleMesh& a, const TriangleMesh& b) {
  ASSERT_EQ(a.num_vertices(), b.num_vertices());
  ASSERT_EQ(a.num_triangles(), b.num_triangles());
  for (std::size_t v = 0; v < a.num_vertices(); ++v) {
    EXPECT_EQ(a.vertices[v], b.vertices[v]) << v;  // bit for bit
    EXPECT_EQ(a.normals[v], b.normals[v]) << v;
    EXPECT_EQ(a.colors[v], b.colors[v]) << v;
  }
  for (std::size_t t = 0; t < a.num_triangles(); ++t) EXPECT_EQ(a.triangles[t], b.triangles[t]);
}

// ------------------------------------------------------------------------------------- keys

TEST(StageKey, ChangesWithTheInputsAndOnlyWithThem) {
  const test::TempDir dir("stage_key");
  const RobotRecording robot = tiny_recording(dir.path());
  const std::string print = recording_fingerprint(robot);
  EXPECT_EQ(print.size(), 16u);
  EXPECT_EQ(recording_fingerprint(robot), print);  // deterministic

  // One byte of one image, or one camera value, changes the fingerprint.
  write_text(dir / "depth" / "1.png", "secone");
  const std::string edited = recording_fingerprint(robot);
  EXPECT_NE(edited, print);
  RobotRecording other_camera = robot;
  other_camera.camera.fx = std::nextafter(2.0, 3.0);
  EXPECT_NE(recording_fingerprint(other_camera), edited);
  // A listed image that goes missing changes it too.
  fs::remove(dir / "depth" / "1.png");
  EXPECT_NE(recording_fingerprint(robot), edited);

  // Texts are length-prefixed: "ab" + "c" is not "a" + "bc".
  StageKey ab_c, a_bc;
  ab_c.add(std::string("ab")).add(std::string("c"));
  a_bc.add(std::string("a")).add(std::string("bc"));
  EXPECT_NE(ab_c.hex(), a_bc.hex());

  // A pose that differs in its last bit gives another key.
  const Trajectory poses({{0.0, awkward_pose(0)}, {0.1, awkward_pose(1)}});
  Trajectory nudged = poses;
  nudged.poses()[1].pose.translation().x() =
      std::nextafter(nudged.poses()[1].pose.translation().x(), 1.0);
  StageKey k1, k2, k3;
  k1.add(poses);
  k2.add(nudged);
  k3.add(poses);
  EXPECT_NE(k1.hex(), k2.hex());
  EXPECT_EQ(k1.hex(), k3.hex());
}

TEST(StageKey, FusionKeysFollowTheSettingsTheStageReads) {
  const test::TempDir dir("stage_key_config");
  const RobotRecording robot = tiny_recording(dir.path());
  StageCache cache(dir / "stages", true);
  const Trajectory poses({{0.0, awkward_pose(0)}, {0.1, awkward_pose(1)}});
  PipelineConfig config;
  const std::string base = cache.fusion_key(robot, "fusion", poses, {}, config);
  EXPECT_EQ(cache.fusion_key(robot, "fusion", poses, {}, config), base);
  EXPECT_NE(cache.fusion_key(robot, "groundtruth_fusion", poses, {}, config), base);
  EXPECT_NE(cache.fusion_key(robot, "fusion", poses, {0.05}, config), base);

  PipelineConfig back_end_changed = config;  // read after fusion: the fusion stays valid
  back_end_changed.pgo.max_iterations += 1;
  back_end_changed.merge.view_every += 1;
  back_end_changed.threads = 1;
  EXPECT_EQ(cache.fusion_key(robot, "fusion", poses, {}, back_end_changed), base);
  PipelineConfig fusion_changed = config;
  fusion_changed.fusion.tsdf.max_weight *= 2;
  EXPECT_NE(cache.fusion_key(robot, "fusion", poses, {}, fusion_changed), base);

  const std::string odometry = cache.odometry_key(robot, config, nullptr);
  PipelineConfig loops_changed = config;  // loop detection comes after tracking
  loops_changed.frontend.detection.min_inliers += 5;
  EXPECT_EQ(cache.odometry_key(robot, loops_changed, nullptr), odometry);
  PipelineConfig tracking_changed = config;
  tracking_changed.frontend.tracking.photometric = !config.frontend.tracking.photometric;
  EXPECT_NE(cache.odometry_key(robot, tracking_changed, nullptr), odometry);
  // A prior changes the tracked poses, and so does a change of the prior.
  const std::string refined = cache.odometry_key(robot, config, &poses);
  EXPECT_NE(refined, odometry);
  Trajectory moved = poses;
  moved.poses().back().pose.translation().x() += 1e-3;
  EXPECT_NE(cache.odometry_key(robot, config, &moved), refined);
}

// ----------------------------------------------------------------------------- stored stages

TEST(StageCache, AFusedMapReadsBackBitForBit) {
  const test::TempDir dir("stage_map");
  const FusedMap map = small_fused_map();
  StageCache(dir / "stages", false).store_fused_map("a", "fusion", "k1", map);

  StageCache fresh(dir / "stages", false);  // a run that does not resume reads nothing
  EXPECT_FALSE(fresh.load_fused_map("a", "fusion", "k1"));

  StageCache resuming(dir / "stages", true);
  EXPECT_FALSE(resuming.load_fused_map("a", "fusion", "k2"));  // another key
  EXPECT_FALSE(resuming.load_fused_map("b", "fusion", "k1"));  // another robot
  EXPECT_TRUE(resuming.reused().empty());
  const std::optional<FusedMap> back = resuming.load_fused_map("a", "fusion", "k1");
  ASSERT_TRUE(back);
  expect_same_meshes(back->mesh, map.mesh);
  ASSERT_EQ(back->submaps.size(), 2u);
  EXPECT_EQ(back->submaps[0].last_stamp, 1.0 / 3.0);
  EXPECT_EQ(back->submaps[1].first_vertex, 3u);
  EXPECT_EQ(back->submaps[1].end_triangle, 2u);
  EXPECT_EQ(back->fused_stamps, map.fused_stamps);
  EXPECT_EQ(back->frames.fused, 5u);
  EXPECT_EQ(back->frames.no_depth_in_range, 1u);
  EXPECT_EQ(back->active_voxels, 1234u);
  EXPECT_EQ(back->memory_bytes, 99999u);
  EXPECT_EQ(back->integrate_seconds, 0.123456789);
  EXPECT_EQ(resuming.reused(), std::vector<std::string>{"fusion a"});
}

// A fusion that streamed its sub-maps through the cache's folder (fuse_robot with a folder) is
// stored by their hashes where they are, and read back streamed; a sub-map file changed after
// its description was written (another run's, killed mid-fusion) makes the stage run again.
TEST(StageCache, AStreamedFusedMapIsStoredByItsSubmapFiles) {
  const test::TempDir dir("stage_streamed");
  const StageCache writer(dir / "stages", false);
  FusedMap held = small_fused_map();  // two sub-maps of one triangle each
  held.mesh.vertices.insert(held.mesh.vertices.end(), {{2, 0, 0}, {2, 1, 0}});
  held.mesh.normals.insert(held.mesh.normals.end(), {{0, 0, 1}, {0, 0, 1}});
  held.mesh.colors.insert(held.mesh.colors.end(), {Rgb8(4, 5, 6), Rgb8(7, 8, 9)});
  held.mesh.triangles = {{0, 1, 2}, {3, 4, 5}};
  held.submaps = {{0.0, 1.0 / 3.0, 0, 3, 0, 1}, {0.4, 0.5, 3, 6, 1, 2}};
  FusedMap streamed = held;
  streamed.mesh = TriangleMesh();
  streamed.submap_folder = writer.submap_folder("a", "fusion");
  fs::create_directories(streamed.submap_folder);
  for (std::size_t k = 0; k < held.submaps.size(); ++k) {
    write_mesh(submap_file(streamed.submap_folder, k), submap_mesh(held, k));
  }
  writer.store_fused_map("a", "fusion", "k1", streamed);
  EXPECT_FALSE(fs::exists(dir / "stages" / "a" / "fusion.ply"));  // no second copy

  StageCache resuming(dir / "stages", true);
  const std::optional<FusedMap> back = resuming.load_fused_map("a", "fusion", "k1");
  ASSERT_TRUE(back);
  EXPECT_EQ(back->submap_folder, streamed.submap_folder);
  expect_same_meshes(whole_mesh(*back), held.mesh);

  FusedMap other = held;
  other.mesh.vertices[4].x() += 1.0f;  // a vertex of the second sub-map
  write_mesh(submap_file(streamed.submap_folder, 1), submap_mesh(other, 1));
  EXPECT_FALSE(resuming.load_fused_map("a", "fusion", "k1"));
}

TEST(StageCache, FilesThatDoNotMatchTheirDescriptionAreNotReused) {
  const test::TempDir dir("stage_damaged");
  const StageCache writer(dir / "stages", false);
  writer.store_fused_map("a", "fusion", "k1", small_fused_map());
  const fs::path mesh = dir / "stages" / "a" / "fusion.ply";
  const fs::path description = dir / "stages" / "a" / "fusion.json";

  // The mesh of another run (killed before its description was written) beside this
  // description: the description names its own mesh's hash.
  FusedMap other = small_fused_map();
  other.mesh.vertices[0].x() += 1.0f;
  write_mesh(mesh, other.mesh);
  StageCache resuming(dir / "stages", true);
  EXPECT_FALSE(resuming.load_fused_map("a", "fusion", "k1"));

  // A truncated description.
  writer.store_fused_map("a", "fusion", "k1", small_fused_map());
  const std::string text = read_bytes(description);
  write_text(description, text.substr(0, text.size() / 2));
  EXPECT_FALSE(resuming.load_fused_map("a", "fusion", "k1"));
  // A description with the key but a field missing.
  nlohmann::json j = nlohmann::json::parse(text);
  j.erase("submaps");
  write_text(description, j.dump());
  EXPECT_FALSE(resuming.load_fused_map("a", "fusion", "k1"));
  EXPECT_TRUE(resuming.reused().empty());
}

TEST(StageCache, OdometryReadsBackBitForBit) {
  const test::TempDir dir("stage_odometry");
  odometry::OdometryResult tracked;
  tracked.trajectory = Trajectory({{0.0, Pose::Identity()}, {1.0 / 30.0, awkward_pose(1)}});
  tracked.stats.robot = "a";
  tracked.stats.frames = 3;
  tracked.stats.failures = 1;
  tracked.stats.segments = {{0, 1, 0.0, 1.0 / 30.0, 2}, {2, 2, 0.1, 0.1, 1}};
  FrameTrackingQuality q;
  q.frame_index = 1;
  q.timestamp = 1.0 / 30.0;
  q.inliers = 17;
  q.geometric_rms_m = 1.0 / 7.0;
  q.failure = TrackingFailure::kJump;
  tracked.stats.frame_quality = {q};
  StageCache(dir / "stages", false).store_odometry("a", "k", tracked);

  StageCache resuming(dir / "stages", true);
  EXPECT_FALSE(resuming.load_odometry("a", "other"));
  const auto back = resuming.load_odometry("a", "k");
  ASSERT_TRUE(back);
  ASSERT_EQ(back->trajectory.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(back->trajectory.poses()[i].timestamp, tracked.trajectory.poses()[i].timestamp);
    EXPECT_EQ(back->trajectory.poses()[i].pose.matrix(),
              tracked.trajectory.poses()[i].pose.matrix());
  }
  ASSERT_EQ(back->stats.segments.size(), 2u);
  EXPECT_EQ(back->stats.segments[1].first_stamp, 0.1);
  EXPECT_EQ(back->stats.failures, 1u);
  ASSERT_EQ(back->stats.frame_quality.size(), 1u);
  EXPECT_EQ(back->stats.frame_quality[0].geometric_rms_m, 1.0 / 7.0);
  EXPECT_EQ(back->stats.frame_quality[0].failure, TrackingFailure::kJump);

  // The stats file of another run beside this description is not paired with it.
  tracked.stats.failures = 0;
  write_odometry_stats(dir / "stages" / "a" / "odometry_stats.json",
                       OdometryStats{"", {tracked.stats}});
  EXPECT_FALSE(resuming.load_odometry("a", "k"));
}

// ------------------------------------------------------------------------------ a whole run

/// The small synthetic dataset run from its images alone (odometry tracked, closures given),
/// with the ground-truth fusion on: every kind of stored stage is made. Its 60 frames walk the
/// room five times faster than a camera is carried, so the tracking breaks into dozens of
/// segments: their starts, which split the sub-maps, must come back exactly too.
PipelineConfig resumable_config() {
  PipelineConfig config;
  config.frontend.odometry = OdometrySource::kRgbd;
  config.fusion.tsdf.voxel_size = 0.03;
  config.fusion.tsdf.truncation = 0.12;
  config.render.enabled = false;
  config.evaluation.sample_spacing = 0.05;
  config.merge.view_every = 1;
  return config;
}

/// Every output but the report (whose timings differ run to run) and config.yaml (the runs differ
/// in output.keep_stages), by relative path.
std::map<std::string, std::string> outputs_of(const fs::path& out) {
  std::map<std::string, std::string> files;
  for (const auto& entry : fs::recursive_directory_iterator(out)) {
    const std::string relative = fs::relative(entry.path(), out).string();
    if (!entry.is_regular_file() || relative == "report.json" || relative == "config.yaml") {
      continue;
    }
    if (relative.rfind("stages/", 0) == 0) continue;
    files[relative] = read_bytes(entry.path());
  }
  return files;
}

TEST(StageCacheRun, AResumedRunReusesEveryStoredStageAndWritesTheSameFiles) {
  Progress::set_enabled(false);
  const test::TempDir dir("stage_run");
  synth::generate_synthetic_dataset(dir / "data", test::small_synthetic());
  PipelineConfig config = resumable_config();

  // A full run, and its stages left as a killed run leaves them.
  config.output.keep_stages = true;
  run_pipeline(dir / "data", dir / "full", config);
  ASSERT_TRUE(fs::exists(dir / "full" / "stages" / "a" / "fusion_submaps" / "00000.ply"));
  fs::create_directories(dir / "killed");
  fs::copy(dir / "full" / "stages", dir / "killed" / "stages", fs::copy_options::recursive);

  config.output.keep_stages = false;
  run_pipeline(dir / "data", dir / "killed", config, /*resume=*/true);
  const auto report = nlohmann::json::parse(read_bytes(dir / "killed" / "report.json"));
  const std::vector<std::string> reused = report["reused_stages"];
  EXPECT_EQ(reused, (std::vector<std::string>{"odometry a", "odometry b", "fusion a", "fusion b",
                                              "groundtruth_fusion a+b"}));
  EXPECT_EQ(report["seconds"].value("odometry", 0.0), 0.0);  // nothing tracked or fused again
  EXPECT_EQ(report["seconds"].value("fusion", 0.0), 0.0);
  EXPECT_FALSE(fs::exists(dir / "killed" / "stages"));  // removed after success (keep_stages off)

  const auto full = outputs_of(dir / "full");
  const auto resumed = outputs_of(dir / "killed");
  ASSERT_GE(full.size(), 6u);  // merged.ply, trajectories, pose graph, odometry, ...
  ASSERT_TRUE(full.count("merged.ply"));
  EXPECT_EQ(resumed.size(), full.size());
  for (const auto& [name, bytes] : full) {
    ASSERT_TRUE(resumed.count(name)) << name;
    EXPECT_TRUE(resumed.at(name) == bytes) << name << " differs after --resume";
  }

  // Another fusion setting: the odometry is still reused, the fusions are not.
  config.fusion.tsdf.max_weight *= 2;
  config.output.keep_stages = true;
  run_pipeline(dir / "data", dir / "full", config, /*resume=*/true);
  const auto changed = nlohmann::json::parse(read_bytes(dir / "full" / "report.json"));
  EXPECT_EQ(changed["reused_stages"].get<std::vector<std::string>>(),
            (std::vector<std::string>{"odometry a", "odometry b"}));
  EXPECT_GT(changed["seconds"].value("fusion", 0.0), 0.0);
}

}  // namespace
