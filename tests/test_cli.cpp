// Tests of the multimesh command line through the built executable (MM_MULTIMESH_EXE): each
// command's main path on a tiny dataset the `synth` command writes here, the documented exit
// codes (2 bad input naming the file and line or the option, 3 unwritable output naming the file)
// with their messages, and the config precedence of `run` (defaults < --config < --set < flags).

#include <fcntl.h>
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/wait.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>

#include "changed_config.h"
#include "multimesh/data/dataset.h"
#include "multimesh/data/io.h"
#include "multimesh/data/odometry_stats.h"
#include "multimesh/data/pose_graph.h"
#include "multimesh/data/trajectory.h"
#include "multimesh/meshing/surface_distance.h"
#include "multimesh/pgo/trajectory_metrics.h"
#include "multimesh/pipeline/config.h"
#include "temp_dir.h"

extern char** environ;

namespace fs = std::filesystem;
using namespace mm;
using json = nlohmann::json;

namespace {

struct CommandResult {
  int exit_code = -1;
  std::string out;  ///< stdout
  std::string err;  ///< stderr
  std::string all() const { return out + err; }
};

std::string read_text(const fs::path& file) {
  std::ifstream in(file);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

void write_text(const fs::path& file, const std::string& text) {
  std::ofstream out(file);
  out << text;
}

/// Runs the built multimesh with `args`; stdout and stderr go through files in `dir`.
CommandResult multimesh(const test::TempDir& dir, const std::vector<std::string>& args) {
  static int call = 0;
  const std::string tag = std::to_string(call++);
  const fs::path out_file = dir / ("stdout_" + tag), err_file = dir / ("stderr_" + tag);
  std::vector<std::string> argv_text = {MM_MULTIMESH_EXE};
  argv_text.insert(argv_text.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : argv_text) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, out_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                   0644);
  posix_spawn_file_actions_addopen(&actions, 2, err_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC,
                                   0644);
  pid_t pid = 0;
  CommandResult result;
  const int spawned = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0) {
    ADD_FAILURE() << "cannot start " << argv[0] << ": " << std::strerror(spawned);
    return result;
  }
  int status = 0;
  waitpid(pid, &status, 0);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
  result.out = read_text(out_file);
  result.err = read_text(err_file);
  return result;
}

/// The text of a failed command, for assertion messages.
std::string shown(const CommandResult& r) {
  return "exit " + std::to_string(r.exit_code) + "\n--- stdout\n" + r.out + "--- stderr\n" + r.err;
}

void expect_contains(const CommandResult& r, const std::string& fragment) {
  EXPECT_NE(r.all().find(fragment), std::string::npos) << "'" << fragment << "' not in\n"
                                                       << shown(r);
}

/// Non-comment lines of a text file.
std::size_t data_lines(const fs::path& file) {
  std::ifstream in(file);
  std::size_t n = 0;
  for (std::string line; std::getline(in, line);) {
    if (line.find_first_not_of(" \t\r") != std::string::npos && line[0] != '#') ++n;
  }
  return n;
}

// The tiny dataset: 2 robots x 60 frames of 64x48 with closures, written by `synth` (seconds).
constexpr int kFrames = 60;
const std::vector<std::string> kTinySynth = {"--robots", "2",  "--frames", "60", "--width", "64",
                                             "--height", "48", "--seed",   "5"};

fs::path tiny_dataset(const test::TempDir& dir) {
  std::vector<std::string> args = {"synth", (dir / "data").string()};
  args.insert(args.end(), kTinySynth.begin(), kTinySynth.end());
  const CommandResult r = multimesh(dir, args);
  EXPECT_EQ(r.exit_code, 0) << shown(r);
  return dir / "data";
}

/// `run` on the tiny dataset with coarse, fast settings (renders and ground-truth fusion off).
std::vector<std::string> tiny_run(const fs::path& data, const fs::path& out) {
  return {"run",          data.string(),
          "-o",           out.string(),
          "--voxel",      "0.04",
          "--truncation", "0.12",
          "--no-render",  "--no-groundtruth-fusion",
          "--set",        "evaluation.sample_spacing=0.05"};
}

// ----------------------------------------------------------------------------- main paths

TEST(CliSynth, WritesTheDatasetItReports) {
  const test::TempDir dir("cli_synth");
  const fs::path data = tiny_dataset(dir);
  const DatasetManifest manifest = load_dataset(data);
  ASSERT_EQ(manifest.robots.size(), 2u);
  for (const RobotRecording& robot : manifest.robots) {
    EXPECT_EQ(data_lines(robot.sequence_dir / "depth.txt"), std::size_t(kFrames));
    EXPECT_EQ(read_tum_trajectory(*robot.groundtruth).size(), std::size_t(kFrames));
    EXPECT_EQ(robot.camera.width, 64);
    // The focal length scales with the width: 262.5 at 320 px.
    EXPECT_DOUBLE_EQ(robot.camera.fx, 262.5 * 64 / 320);
  }
  ASSERT_TRUE(manifest.ground_truth_mesh && manifest.loop_closures);
  // The summary line's closure counts are the file's.
  std::vector<std::string> args = {"synth", (dir / "again").string()};
  args.insert(args.end(), kTinySynth.begin(), kTinySynth.end());
  const CommandResult r = multimesh(dir, args);
  ASSERT_EQ(r.exit_code, 0) << shown(r);
  expect_contains(r, "synth: wrote 2 robots x 60 frames (64x48)");
  std::smatch m;
  const std::string text = r.all();
  ASSERT_TRUE(std::regex_search(text, m, std::regex(R"((\d+) inliers \(.*\) \+ (\d+) outliers)")))
      << shown(r);
  EXPECT_EQ(std::stoul(m[1]) + std::stoul(m[2]), data_lines(*manifest.loop_closures));
  // Same seed, same dataset.
  EXPECT_EQ(read_text(dir / "again" / "loop_closures.txt"), read_text(*manifest.loop_closures));
}

TEST(CliSplit, SplitsOneRecordingIntoConsecutiveRobots) {
  const test::TempDir dir("cli_split");
  const CommandResult synth = multimesh(dir, {"synth", (dir / "one").string(), "--robots", "1",
                                              "--frames", "40", "--width", "64", "--height", "48"});
  ASSERT_EQ(synth.exit_code, 0) << shown(synth);
  const CommandResult r =
      multimesh(dir, {"split", (dir / "one").string(), (dir / "split").string(), "--robots", "2",
                      "--overlap", "4", "--outlier-ratio", "0"});
  ASSERT_EQ(r.exit_code, 0) << shown(r);
  const DatasetManifest split = load_dataset(dir / "split");
  ASSERT_EQ(split.robots.size(), 2u);
  const std::size_t a = data_lines(split.robots[0].sequence_dir / "depth.txt");
  const std::size_t b = data_lines(split.robots[1].sequence_dir / "depth.txt");
  // Consecutive segments sharing 4 frames cover the 40 frames.
  EXPECT_EQ(a + b, 40u + 4u);
  expect_contains(r, "split: 2 robots (" + std::to_string(a) + ", " + std::to_string(b));
  // Each segment's ground truth is the source's at the same stamps.
  const Trajectory source = read_tum_trajectory(*load_dataset(dir / "one").robots[0].groundtruth);
  const Trajectory second = read_tum_trajectory(*split.robots[1].groundtruth);
  ASSERT_EQ(second.size(), b);
  const StampedPose& p = second.poses().front();
  EXPECT_LT((source.at(p.timestamp)->translation() - p.pose.translation()).norm(), 1e-6);
}

TEST(CliMap, FusesEachRobotOntoTheTrueSurface) {
  const test::TempDir dir("cli_map");
  const fs::path data = tiny_dataset(dir);
  const CommandResult r =
      multimesh(dir, {"map", data.string(), "-o", (dir / "map").string(), "--poses", "groundtruth",
                      "--voxel", "0.04", "--trunc", "0.12"});
  ASSERT_EQ(r.exit_code, 0) << shown(r);
  const json stats = json::parse(read_text(dir / "map" / "stats.json"));
  const TriangleMesh truth = read_mesh(data / "gt_mesh.ply");
  for (const char* id : {"a", "b"}) {
    EXPECT_EQ(stats["robots"][id]["frames_integrated"].get<int>(), kFrames) << id;
    const TriangleMesh mesh = read_mesh(dir / "map" / id / "mesh.ply");
    EXPECT_EQ(stats["robots"][id]["triangles"].get<std::size_t>(), mesh.num_triangles());
    meshing::SurfaceSampling sampling;
    sampling.spacing = 0.02;
    // At true poses the map lies on the scene: measured 6.5 mm mean at 4 cm voxels and 80x60.
    EXPECT_LT(meshing::surface_distance(mesh, truth, sampling).mean, 0.012) << id;
  }
}

// The tiny dataset's robot folders read as plain TUM folders, one robot each, with the camera
// given: the same maps as through the manifest, and the manifest they were read through written to
// OUT.
TEST(CliMap, TumFoldersWithACameraAreRobotsAndTheManifestIsWritten) {
  const test::TempDir dir("cli_map_tum");
  const fs::path data = tiny_dataset(dir);
  const DatasetManifest given = load_dataset(data);
  const PinholeCamera& c = given.robots[0].camera;
  std::ostringstream camera;
  camera.precision(17);
  camera << c.width << "," << c.height << "," << c.fx << "," << c.fy << "," << c.cx << "," << c.cy
         << "," << c.depth_scale;
  const CommandResult r =
      multimesh(dir, {"map", (data / "robot_a").string(), (data / "robot_b").string(), "--camera",
                      camera.str(), "-o", (dir / "tum").string(), "--poses", "groundtruth",
                      "--voxel", "0.04", "--trunc", "0.12"});
  ASSERT_EQ(r.exit_code, 0) << shown(r);
  const DatasetManifest read = load_dataset(dir / "tum" / "input_dataset.yaml");
  ASSERT_EQ(read.robots.size(), 2u);
  EXPECT_EQ(read.robots[1].id, "b");
  EXPECT_TRUE(read.robots[1].groundtruth);
  EXPECT_FALSE(read.robots[1].odometry);  // a TUM folder's odometry is the front end's to make
  EXPECT_EQ(read.robots[1].camera.fx, c.fx);
  const CommandResult through_manifest =
      multimesh(dir, {"map", data.string(), "-o", (dir / "manifest").string(), "--poses",
                      "groundtruth", "--voxel", "0.04", "--trunc", "0.12"});
  ASSERT_EQ(through_manifest.exit_code, 0) << shown(through_manifest);
  for (const char* id : {"a", "b"}) {
    EXPECT_EQ(read_text(dir / "tum" / id / "mesh.ply"),
              read_text(dir / "manifest" / id / "mesh.ply"))
        << id;
  }
  // Without a camera, or with one that is not, exit 2 naming what is missing.
  const CommandResult no_camera =
      multimesh(dir, {"map", (data / "robot_a").string(), "-o", (dir / "none").string()});
  EXPECT_EQ(no_camera.exit_code, 2);
  EXPECT_NE(no_camera.err.find("needs --camera"), std::string::npos) << shown(no_camera);
  const CommandResult bad_camera = multimesh(
      dir, {"map", (data / "robot_a").string(), "--camera", "fr9", "-o", (dir / "bad").string()});
  EXPECT_EQ(bad_camera.exit_code, 2);
  EXPECT_NE(bad_camera.err.find("--camera 'fr9'"), std::string::npos) << shown(bad_camera);
}

TEST(CliVersion, NamesTheVersionAndTheCommit) {
  const test::TempDir dir("cli_version");
  const CommandResult r = multimesh(dir, {"--version"});
  EXPECT_EQ(r.exit_code, 0) << shown(r);
  // "multimesh 0.1.0 (<12 hex digits>[ with local changes])", or "(unknown commit)" outside git.
  EXPECT_TRUE(std::regex_search(
      r.out,
      std::regex(
          R"(^multimesh \d+\.\d+\.\d+ \(([0-9a-f]{12}( with local changes)?|unknown commit)\))")))
      << shown(r);
}

TEST(CliRender, RendersTheTrueMapWhereTheSensorSawIt) {
  const test::TempDir dir("cli_render");
  const fs::path data = tiny_dataset(dir);
  const CommandResult r =
      multimesh(dir, {"render", (data / "gt_mesh.ply").string(), data.string(), "-o",
                      (dir / "render").string(), "--robot", "a", "--poses", "groundtruth",
                      "--every", "20", "--overview-width", "64", "--overview-height", "48"});
  ASSERT_EQ(r.exit_code, 0) << shown(r);
  const json report = json::parse(read_text(dir / "render" / "consistency.json"));
  // Frames 0, 20, 40 of 60.
  ASSERT_EQ(report["frames"].size(), 3u);
  for (const json& frame : report["frames"]) {
    EXPECT_TRUE(fs::exists(dir / "render" / frame["image"].get<std::string>()));
  }
  // The true mesh from the true poses: only the depth noise is left (measured median 3.1 mm).
  EXPECT_LT(report["overall"]["median_abs_depth_residual_m"].get<double>(), 0.006);
  EXPECT_TRUE(fs::exists(dir / "render" / "overview_top.png"));
}

/// A 20-pose circle with exact odometry, three true loop closures and one 2 m off.
PoseGraph circle_graph() {
  PoseGraph graph;
  std::vector<Pose> truth;
  for (int i = 0; i < 20; ++i) {
    Pose p = Pose::Identity();
    const double angle = 2 * M_PI * i / 20;
    p.linear() = Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    p.translation() = Eigen::Vector3d(std::cos(angle), std::sin(angle), 0);
    truth.push_back(p);
    // Drifted start: 1 cm more per pose along x.
    Pose drifted = p;
    drifted.translation().x() += 0.01 * i;
    graph.vertices[make_key('a', i)] = drifted;
  }
  const auto edge = [&](int i, int j, EdgeKind kind, const Pose& offset) {
    PoseGraphEdge e;
    e.from = make_key('a', i);
    e.to = make_key('a', j);
    e.measurement = truth[i].inverse() * truth[j] * offset;
    e.information = Eigen::Matrix<double, 6, 6>::Identity() * 1e4;
    e.kind = kind;
    graph.edges.push_back(e);
  };
  for (int i = 0; i + 1 < 20; ++i) edge(i, i + 1, EdgeKind::kOdometry, Pose::Identity());
  for (int i : {0, 3, 6}) edge(i + 12, i, EdgeKind::kLoopClosure, Pose::Identity());
  Pose wrong = Pose::Identity();
  wrong.translation() = Eigen::Vector3d(2.0, 0, 0);
  edge(15, 9, EdgeKind::kLoopClosure, wrong);
  return graph;
}

TEST(CliPgo, RejectsTheOutlierAndWritesTheOptimum) {
  const test::TempDir dir("cli_pgo");
  write_g2o(dir / "in.g2o", circle_graph());
  const CommandResult r =
      multimesh(dir, {"pgo", (dir / "in.g2o").string(), "-o", (dir / "out.g2o").string(), "--stats",
                      (dir / "stats.json").string()});
  ASSERT_EQ(r.exit_code, 0) << shown(r);
  const json stats = json::parse(read_text(dir / "stats.json"));
  EXPECT_EQ(stats["inliers"].get<int>(), 3);
  EXPECT_EQ(stats["outliers"].get<int>(), 1);
  ASSERT_EQ(stats["rejected_edges"].size(), 1u);
  EXPECT_EQ(stats["rejected_edges"][0][0].get<Key>(), make_key('a', 15));
  EXPECT_EQ(stats["rejected_edges"][0][1].get<Key>(), make_key('a', 9));
  // Every edge kept is exact, so the optimum is the circle: each relative pose to 1e-6 m.
  const PoseGraph out = read_g2o({dir / "out.g2o"});
  const PoseGraph truth = circle_graph();
  ASSERT_EQ(out.vertices.size(), 20u);
  for (int i = 0; i + 1 < 20; ++i) {
    const Pose rel =
        out.vertices.at(make_key('a', i)).inverse() * out.vertices.at(make_key('a', i + 1));
    EXPECT_LT((rel.translation() - truth.edges[i].measurement.translation()).norm(), 1e-6) << i;
  }
}

TEST(CliPgo, WithMpiButNoMpirunItIsOneRankWithTheSameAnswer) {
  // `--mpi` started without mpirun is a run of one rank: the gathering mode is the plain back end
  // (the same file, byte for byte), the distributed one rejects the same closure.
  const test::TempDir dir("cli_pgo_mpi");
  write_g2o(dir / "in.g2o", circle_graph());
  const std::string in = (dir / "in.g2o").string();
  ASSERT_EQ(multimesh(dir, {"pgo", in, "-o", (dir / "plain.g2o").string()}).exit_code, 0);
  const CommandResult gather = multimesh(
      dir, {"pgo", in, "-o", (dir / "gather.g2o").string(), "--mpi", "--mpi-mode", "gather"});
  ASSERT_EQ(gather.exit_code, 0) << shown(gather);
  EXPECT_EQ(read_text(dir / "gather.g2o"), read_text(dir / "plain.g2o"));
  const CommandResult distributed =
      multimesh(dir, {"pgo", in, "-o", (dir / "distributed.g2o").string(), "--mpi", "--stats",
                      (dir / "stats.json").string()});
  ASSERT_EQ(distributed.exit_code, 0) << shown(distributed);
  const json stats = json::parse(read_text(dir / "stats.json"));
  EXPECT_EQ(stats["ranks"].get<int>(), 1);
  EXPECT_EQ(stats["mpi_mode"].get<std::string>(), "distributed");
  ASSERT_EQ(stats["rejected_edges"].size(), 1u);
  EXPECT_EQ(stats["rejected_edges"][0][0].get<Key>(), make_key('a', 15));
}

TEST(CliEvalTraj, AteOfARigidlyMovedTrajectoryIsZeroAligned) {
  const test::TempDir dir("cli_eval");
  std::vector<StampedPose> truth, moved;
  for (int i = 0; i < 30; ++i) {
    Pose p = Pose::Identity();
    p.linear() = Eigen::AngleAxisd(0.05 * i, Eigen::Vector3d::UnitY()).toRotationMatrix();
    p.translation() = Eigen::Vector3d(0.1 * i, 0.02 * i * i / 30.0, 0.3 * std::sin(0.2 * i));
    truth.push_back({10.0 + 0.1 * i, p});
    Pose q = p;
    q.translation() += Eigen::Vector3d(0.3, 0, 0.4);  // 0.5 m away, unaligned
    moved.push_back({10.0 + 0.1 * i, q});
  }
  write_tum_trajectory(dir / "truth.txt", Trajectory(truth));
  write_tum_trajectory(dir / "moved.txt", Trajectory(moved));
  const CommandResult r =
      multimesh(dir, {"eval-traj", (dir / "moved.txt").string(), (dir / "truth.txt").string(),
                      "--json", (dir / "ate.json").string()});
  ASSERT_EQ(r.exit_code, 0) << shown(r);
  const json figures = json::parse(read_text(dir / "ate.json"));
  const json& robot = figures["per_robot"][0];
  EXPECT_EQ(robot["pairs"].get<int>(), 30);
  // The files keep 9 decimals: 1e-8 m.
  EXPECT_NEAR(robot["ate_rmse"].get<double>(), 0.0, 1e-8);
  EXPECT_NEAR(robot["ate_rmse_unaligned"].get<double>(), 0.5, 1e-8);
  EXPECT_NEAR(robot["rpe_translation_rmse"].get<double>(), 0.0, 1e-8);
}

// Three robots x 90 frames of 320x240 at a walking pace (0.3 laps of the room in 3 s), each
// losing its depth for 3 frames once: what `odometry` and `loops` need to work on (seconds).
fs::path dropout_dataset(const test::TempDir& dir) {
  const CommandResult r =
      multimesh(dir, {"synth", (dir / "data").string(), "--robots", "3", "--frames", "90", "--laps",
                      "0.3", "--seed", "5", "--dropouts", "1", "--dropout-frames", "3", "3"});
  EXPECT_EQ(r.exit_code, 0) << shown(r);
  return dir / "data";
}

TEST(CliOdometryAndLoops, TrackThroughADropoutAndCloseLoopsFromWhatOdometryWrote) {
  const test::TempDir dir("cli_odometry");
  const fs::path data = dropout_dataset(dir);
  const CommandResult tracked =
      multimesh(dir, {"odometry", data.string(), "-o", (dir / "odometry").string()});
  ASSERT_EQ(tracked.exit_code, 0) << shown(tracked);
  const OdometryStats stats = read_odometry_stats(dir / "odometry" / "odometry_stats.json");
  ASSERT_EQ(stats.robots.size(), 3u);
  for (const RobotOdometryStats& robot : stats.robots) {
    // The dropout is bridged from the keyframe before it: one segment, one break of 3 frames.
    EXPECT_EQ(robot.segments.size(), 1u) << robot.robot;
    ASSERT_EQ(robot.breaks.size(), 1u) << robot.robot;
    EXPECT_EQ(robot.breaks[0].frames_missing, 3u) << robot.robot;
    EXPECT_TRUE(robot.breaks[0].bridged) << robot.robot;
    const Trajectory odometry = read_tum_trajectory(dir / "odometry" / (robot.robot + ".txt"));
    EXPECT_EQ(odometry.size(), 87u) << robot.robot;  // every frame but the 3 without depth
    const Trajectory truth =
        read_tum_trajectory(data / ("robot_" + robot.robot) / "groundtruth.txt");
    // Measured 0.3-0.4 mm.
    EXPECT_LT(pgo::evaluate_trajectory(odometry, truth).ate_rmse, 0.005) << robot.robot;
  }

  const fs::path closures = dir / "loops" / "loop_closures.txt";
  const CommandResult looped = multimesh(dir, {"loops", data.string(), "-o", closures.string(),
                                               "--odometry", (dir / "odometry").string()});
  ASSERT_EQ(looped.exit_code, 0) << shown(looped);
  const std::vector<LoopClosure> found = read_loop_closures(closures);
  ASSERT_GE(found.size(), 1u);  // measured 1, between b and c
  EXPECT_EQ(data_lines(dir / "loops" / "loop_closures_info.txt"), found.size());
  const DatasetManifest manifest = load_dataset(data);
  for (const LoopClosure& c : found) {
    const Trajectory ti = read_tum_trajectory(data / ("robot_" + c.robot_i) / "groundtruth.txt");
    const Trajectory tj = read_tum_trajectory(data / ("robot_" + c.robot_j) / "groundtruth.txt");
    const Pose truth = ti.at(c.stamp_i)->inverse() * *tj.at(c.stamp_j);
    EXPECT_LT((truth.translation() - c.T_ci_cj.translation()).norm(), 0.05);
    EXPECT_LT(rotation_angle_between(truth, c.T_ci_cj) * 180 / M_PI, 3.0);
  }

  // A missing trajectory in --odometry is bad input naming the file.
  fs::remove(dir / "odometry" / "b.txt");
  const CommandResult missing = multimesh(dir, {"loops", data.string(), "-o", closures.string(),
                                                "--odometry", (dir / "odometry").string()});
  EXPECT_EQ(missing.exit_code, 2) << shown(missing);
  expect_contains(missing, (dir / "odometry" / "b.txt").string());
}

TEST(CliRun, RunsThePipelineAndReportsEveryRobot) {
  const test::TempDir dir("cli_run");
  const fs::path data = tiny_dataset(dir);
  const CommandResult r = multimesh(dir, tiny_run(data, dir / "out"));
  ASSERT_EQ(r.exit_code, 0) << shown(r);
  const json report = json::parse(read_text(dir / "out" / "report.json"));
  ASSERT_EQ(report["robots"].size(), 2u);
  for (const json& robot : report["robots"]) {
    EXPECT_EQ(robot["frames_fused"].get<int>(), kFrames) << robot["id"];
  }
  const int inliers = report["pose_graph"]["inliers"].get<int>();
  EXPECT_EQ(std::size_t(inliers), data_lines(dir / "out" / "loop_closures_inliers.txt"));
  expect_contains(r, "run: 2 robots, " +
                         std::to_string(report["pose_graph"]["loop_closures_used"].get<int>()) +
                         " closures (" + std::to_string(inliers) + " kept");
  EXPECT_TRUE(fs::exists(dir / "out" / "merged.ply"));
}

// ---------------------------------------------------------------------------------- config

TEST(CliRunConfig, DefaultsThenFileThenSetThenFlags) {
  const test::TempDir dir("cli_precedence");
  const fs::path data = tiny_dataset(dir);
  // Each key is given at every level up to the one that must win.
  write_text(dir / "c.yaml",
             "fusion:\n  voxel_size: 0.06\n  truncation: 0.2\n  max_depth: 3.5\n"
             "deformation:\n  k: 3\n  node_grid: 0.6\nthreads: 1\n");
  std::vector<std::string> args = {"run",          data.string(),
                                   "-o",           (dir / "out").string(),
                                   "--voxel",      "0.04",
                                   "--config",     (dir / "c.yaml").string(),
                                   "--set",        "fusion.voxel_size=0.05",
                                   "--set",        "deformation.k=2",
                                   "--set",        "fusion.max_frames=20",
                                   "--max-frames", "18",
                                   "--no-render",  "--no-groundtruth-fusion",
                                   "--set",        "evaluation.sample_spacing=0.05"};
  const CommandResult r = multimesh(dir, args);
  ASSERT_EQ(r.exit_code, 0) << shown(r);
  const pipeline::PipelineConfig used = pipeline::load_config(dir / "out" / "config.yaml");
  const pipeline::PipelineConfig defaults;
  EXPECT_EQ(used.fusion.tsdf.voxel_size, 0.04);     // flag > --set > file
  EXPECT_EQ(used.fusion.max_frames, 18u);           // flag > --set
  EXPECT_EQ(used.deformation.k, 2);                 // --set > file
  EXPECT_EQ(used.fusion.tsdf.truncation, 0.2);      // file > default
  EXPECT_EQ(used.deformation.node_grid, 0.6);       // file > default
  EXPECT_EQ(used.threads, 1);                       // file > default
  EXPECT_EQ(used.evaluation.sample_spacing, 0.05);  // --set > default
  EXPECT_EQ(used.keyframes.min_translation, defaults.keyframes.min_translation);
  // The run used them: 18 frames per robot.
  const json report = json::parse(read_text(dir / "out" / "report.json"));
  for (const json& robot : report["robots"]) EXPECT_EQ(robot["frames_fused"].get<int>(), 18);
}

TEST(CliRunConfig, ListConfigPrintsTheDefaultsAsLoadableYaml) {
  const test::TempDir dir("cli_list");
  const CommandResult r = multimesh(dir, {"run", "--list-config"});
  ASSERT_EQ(r.exit_code, 0) << shown(r);
  EXPECT_EQ(r.out, pipeline::config_to_yaml(pipeline::PipelineConfig{}));
  write_text(dir / "listed.yaml", r.out);
  // Every key is listed, and what is listed loads back to the defaults.
  const auto lines = test::config_lines(r.out);
  ASSERT_EQ(lines.size(), pipeline::config_keys().size());
  for (std::size_t k = 0; k < lines.size(); ++k)
    EXPECT_EQ(lines[k].first, pipeline::config_keys()[k]);
  EXPECT_EQ(pipeline::config_to_yaml(pipeline::load_config(dir / "listed.yaml")), r.out);
}

TEST(CliRunConfig, ListConfigShowsEveryKeyOfTheLoadedConfig) {
  // --list-config after --config and --set lists the config the run would use: with every key
  // changed in the file, every listed value is the file's, and --set still applies on top.
  const test::TempDir dir("cli_list_changed");
  pipeline::PipelineConfig changed = test::every_key_changed();
  write_text(dir / "all.yaml", pipeline::config_to_yaml(changed));
  const CommandResult r = multimesh(dir, {"run", "--config", (dir / "all.yaml").string(), "--set",
                                          "deformation.k=7", "--list-config"});
  ASSERT_EQ(r.exit_code, 0) << shown(r);
  changed.deformation.k = 7;
  EXPECT_EQ(r.out, pipeline::config_to_yaml(changed));
}

// ------------------------------------------------------------------------------ exit codes

TEST(CliExitCodes, BadInputIsTwoAndNamesTheFileAndLine) {
  const test::TempDir dir("cli_bad_input");
  const fs::path data = tiny_dataset(dir);
  // A malformed pose on line 3 of robot a's odometry.
  const fs::path odometry = data / "robot_a" / "odometry.txt";
  std::string text = read_text(odometry);
  std::istringstream lines(text);
  std::string rewritten, line;
  for (int n = 1; std::getline(lines, line); ++n)
    rewritten += (n == 3 ? "1000.1 0 0 x" : line) + "\n";
  write_text(odometry, rewritten);
  const CommandResult run = multimesh(dir, tiny_run(data, dir / "out"));
  EXPECT_EQ(run.exit_code, 2) << shown(run);
  expect_contains(run, odometry.string() + ":3");
  // Nothing of a run that could not read its input looks finished.
  EXPECT_FALSE(fs::exists(dir / "out" / "report.json"));

  const CommandResult missing =
      multimesh(dir, {"map", (dir / "nowhere").string(), "-o", (dir / "m").string()});
  EXPECT_EQ(missing.exit_code, 2) << shown(missing);
  expect_contains(missing, (dir / "nowhere").string());

  write_text(dir / "bad.yaml", "fusion:\n  voxel_size: 0.02\n\npgo:\n  robust: maybe\n");
  const CommandResult config = multimesh(dir, {"run", data.string(), "-o", (dir / "o2").string(),
                                               "--config", (dir / "bad.yaml").string()});
  EXPECT_EQ(config.exit_code, 2) << shown(config);
  expect_contains(config, (dir / "bad.yaml").string() + ":5");
  expect_contains(config, "pgo.robust");

  const CommandResult set = multimesh(
      dir, {"run", data.string(), "-o", (dir / "o3").string(), "--set", "fusion.voxel_size=-1"});
  EXPECT_EQ(set.exit_code, 2) << shown(set);
  expect_contains(set, "--set: key fusion.voxel_size: must be > 0");
  const CommandResult unknown = multimesh(
      dir, {"run", data.string(), "-o", (dir / "o4").string(), "--set", "fusion.voxel=0.1"});
  EXPECT_EQ(unknown.exit_code, 2) << shown(unknown);
  expect_contains(unknown, "unknown config key 'fusion.voxel'");

  write_text(dir / "bad.g2o", "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\nVERTEX_SE3:QUAT 1 0 0\n");
  const CommandResult g2o =
      multimesh(dir, {"pgo", (dir / "bad.g2o").string(), "-o", (dir / "x.g2o").string()});
  EXPECT_EQ(g2o.exit_code, 2) << shown(g2o);
  expect_contains(g2o, (dir / "bad.g2o").string() + ":2");
  EXPECT_FALSE(fs::exists(dir / "x.g2o"));

  const CommandResult odd = multimesh(dir, {"eval-traj", odometry.string()});
  EXPECT_EQ(odd.exit_code, 2) << shown(odd);
  expect_contains(odd, "in pairs ESTIMATE GROUND_TRUTH (got 1 files)");
}

TEST(CliExitCodes, UnwritableOutputIsThreeAndNamesTheFile) {
  const test::TempDir dir("cli_bad_output");
  const fs::path data = tiny_dataset(dir);
  // A file where a folder must be: no permission bits involved, so it holds for root too.
  write_text(dir / "blocker", "a file\n");
  const fs::path under = dir / "blocker" / "out";

  const CommandResult run = multimesh(dir, tiny_run(data, under));
  EXPECT_EQ(run.exit_code, 3) << shown(run);
  expect_contains(run, "cannot write output: " + under.string());

  const CommandResult map = multimesh(dir, {"map", data.string(), "-o", under.string(), "--voxel",
                                            "0.05", "--trunc", "0.15", "--max-frames", "2"});
  EXPECT_EQ(map.exit_code, 3) << shown(map);
  expect_contains(map, under.string());

  const CommandResult synth = multimesh(dir, {"synth", under.string(), "--frames", "2"});
  EXPECT_EQ(synth.exit_code, 3) << shown(synth);
  expect_contains(synth, under.string());

  write_g2o(dir / "in.g2o", circle_graph());
  const fs::path g2o = dir / "blocker" / "out.g2o";
  const CommandResult pgo = multimesh(dir, {"pgo", (dir / "in.g2o").string(), "-o", g2o.string()});
  EXPECT_EQ(pgo.exit_code, 3) << shown(pgo);
  expect_contains(pgo, g2o.string());

  const fs::path truth = data / "robot_a" / "groundtruth.txt";
  const fs::path json_file = dir / "blocker" / "ate.json";
  const CommandResult eval =
      multimesh(dir, {"eval-traj", truth.string(), truth.string(), "--json", json_file.string()});
  EXPECT_EQ(eval.exit_code, 3) << shown(eval);
  expect_contains(eval, json_file.string());
  // The blocker is untouched: nothing was written through or beside it.
  EXPECT_EQ(read_text(dir / "blocker"), "a file\n");
}

TEST(CliExitCodes, ParseErrorsAreTwoAndNameTheOption) {
  const test::TempDir dir("cli_parse");
  const CommandResult none = multimesh(dir, {});
  EXPECT_EQ(none.exit_code, 2) << shown(none);
  expect_contains(none, "subcommand");

  const CommandResult unknown = multimesh(dir, {"run", "--bogus"});
  EXPECT_EQ(unknown.exit_code, 2) << shown(unknown);
  expect_contains(unknown, "--bogus");

  const CommandResult required = multimesh(dir, {"pgo", "in.g2o"});
  EXPECT_EQ(required.exit_code, 2) << shown(required);
  expect_contains(required, "--output");

  const CommandResult range = multimesh(dir, {"synth", (dir / "d").string(), "--robots", "0"});
  EXPECT_EQ(range.exit_code, 2) << shown(range);
  expect_contains(range, "--robots");
  EXPECT_FALSE(fs::exists(dir / "d"));

  const CommandResult number = multimesh(dir, {"run", "--voxel", "abc"});
  EXPECT_EQ(number.exit_code, 2) << shown(number);
  expect_contains(number, "--voxel");

  const CommandResult help = multimesh(dir, {"run", "--help"});
  EXPECT_EQ(help.exit_code, 0) << shown(help);
  expect_contains(help, "--list-config");
}

}  // namespace
