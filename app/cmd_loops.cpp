// `multimesh loops DATASET -o loop_closures.txt [--odometry DIR]`: loop-closure detection on the
// robots' own images (docs/loops.md). Writes the dataset format and, beside it, each closure's
// information, inliers and score (<output stem>_info.txt).

#include <spdlog/spdlog.h>

#include <map>
#include <memory>
#include <optional>

#include "commands.h"
#include "multimesh/data/closure_evidence.h"
#include "multimesh/data/dataset.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/odometry_stats.h"
#include "multimesh/data/stopwatch.h"
#include "multimesh/loops/detect.h"
#include "multimesh/loops/keyframes.h"

namespace mm::app {
namespace fs = std::filesystem;
namespace {

struct LoopsCommand {
  std::string dataset;
  std::string output;
  std::string odometry_dir;
  loops::KeyframeOptions keyframes;
  loops::LoopOptions detection;
};

/// The side file's name: loop_closures.txt -> loop_closures_info.txt.
fs::path evidence_path(const fs::path& output) {
  return output.parent_path() / (output.stem().string() + "_info" + output.extension().string());
}

/// A robot's odometry for keyframe spacing: DIR/<id>.txt if --odometry was given (it must be
/// there), else the dataset's, else none (poses are a hint only).
std::optional<Trajectory> odometry_of(const RobotRecording& robot, const std::string& dir) {
  if (!dir.empty()) {
    const fs::path file = fs::path(dir) / (robot.id + ".txt");
    if (!fs::exists(file)) throw InputError(file, "no odometry for robot " + robot.id);
    return read_tum_trajectory(file);
  }
  if (robot.odometry) return read_tum_trajectory(*robot.odometry);
  return std::nullopt;
}

/// Per robot, where `multimesh odometry` (DIR/odometry_stats.json, if DIR has one) started its
/// trajectory again after a break it did not bridge.
std::map<std::string, std::vector<double>> segment_starts_of(const std::string& dir) {
  std::map<std::string, std::vector<double>> starts;
  if (dir.empty() || !fs::exists(fs::path(dir) / "odometry_stats.json")) return starts;
  for (const RobotOdometryStats& r :
       read_odometry_stats(fs::path(dir) / "odometry_stats.json").robots) {
    for (std::size_t s = 1; s < r.segments.size(); ++s) {
      starts[r.robot].push_back(r.segments[s].first_stamp);
    }
  }
  return starts;
}

void run(const LoopsCommand& c) {
  Stopwatch clock;
  c.keyframes.check();
  c.detection.check();
  const DatasetManifest manifest = load_dataset(c.dataset);
  std::vector<loops::RobotKeyframes> robots;
  const std::map<std::string, std::vector<double>> starts = segment_starts_of(c.odometry_dir);
  for (const RobotRecording& robot : manifest.robots) {
    const std::optional<Trajectory> odometry = odometry_of(robot, c.odometry_dir);
    robots.push_back(loops::extract_keyframes(robot, odometry ? &*odometry : nullptr, c.keyframes));
    if (const auto it = starts.find(robot.id); it != starts.end()) {
      robots.back().segment_starts = it->second;
    }
  }
  const double seconds_keyframes = clock.seconds();
  const loops::LoopDetection detection = loops::detect_loop_closures(robots, c.detection);
  std::vector<LoopClosure> closures;
  for (const ClosureEvidence& e : detection.closures) closures.push_back(e.closure);
  write_loop_closures(c.output, closures);
  write_closure_evidence(evidence_path(c.output), detection.closures);

  std::map<std::string, std::size_t> per_pair;
  for (const LoopClosure& l : closures) ++per_pair[l.robot_i + "-" + l.robot_j];
  std::string pairs;
  for (const auto& [pair, n] : per_pair)
    pairs += (pairs.empty() ? "" : ", ") + pair + " " + std::to_string(n);
  const loops::LoopStats& s = detection.stats;
  spdlog::info(
      "loops: {} closures ({}) from {} candidates ({} across odometry breaks, {} passed the "
      "features) of {} keyframes",
      closures.size(), pairs.empty() ? "none" : pairs, s.candidates, s.relocalisation_candidates,
      s.feature_verified, s.keyframes);
  spdlog::info(
      "loops: {:.1f} s: keyframes {:.1f} s, vocabulary {:.1f} s, retrieval {:.2f} s, "
      "verification {:.1f} s ({:.1f} ms a keyframe); wrote {} and {}",
      clock.seconds(), seconds_keyframes, s.seconds_vocabulary, s.seconds_retrieval,
      s.seconds_verification, 1e3 * clock.seconds() / double(std::max<std::size_t>(s.keyframes, 1)),
      c.output, evidence_path(c.output).string());
}

}  // namespace

void add_loops_command(CLI::App& app, int& exit_code) {
  auto c = std::make_shared<LoopsCommand>();
  CLI::App* cmd = app.add_subcommand(
      "loops",
      "Detect loop closures within and between robots from their images (ORB bag of words, "
      "3D-3D RANSAC, point-to-plane ICP); writes loop_closures.txt and its _info.txt side file");
  cmd->add_option("DATASET", c->dataset, "Dataset folder or its dataset.yaml")->required();
  cmd->add_option("-o,--output", c->output, "Loop closures to write (dataset format)")->required();
  cmd->add_option("--odometry", c->odometry_dir,
                  "Folder of per-robot TUM trajectories <robot>.txt (as `multimesh odometry` "
                  "writes them) for keyframe spacing; default: the dataset's odometry, if any");
  cmd->add_option("--keyframe-interval", c->keyframes.interval_s, "Seconds between keyframes")
      ->capture_default_str();
  cmd->add_option("--features", c->keyframes.max_features, "ORB features per keyframe")
      ->capture_default_str();
  cmd->add_option("--candidates", c->detection.candidates_per_keyframe,
                  "Place-recognition candidates verified per keyframe")
      ->capture_default_str();
  cmd->add_option("--min-inliers", c->detection.min_inliers,
                  "Feature matches that must agree on the motion")
      ->capture_default_str();
  cmd->add_option("--min-time-gap", c->detection.min_time_gap_s,
                  "Seconds within which one robot's keyframes are not paired")
      ->capture_default_str();
  cmd->callback([c, &exit_code] {
    run(*c);
    exit_code = 0;
  });
}

}  // namespace mm::app
