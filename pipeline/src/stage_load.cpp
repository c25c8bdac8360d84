// Stage "load" (stages.h): the dataset's manifest, trajectories and loop closures.

#include <spdlog/spdlog.h>

#include <algorithm>
#include <fstream>
#include <sstream>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/pipeline/stages.h"

namespace mm::pipeline {
namespace fs = std::filesystem;

double StageTimes::operator[](const std::string& stage) const {
  const auto it = seconds_.find(stage);
  return it == seconds_.end() ? 0.0 : it->second;
}

bool RunInputs::all_robots_have_truth() const {
  return !robots.empty() && std::all_of(robots.begin(), robots.end(),
                                        [](const RobotInput& r) { return bool(r.truth); });
}

namespace {

/// loop_closures_truth.txt of a synthetic dataset (beside loop_closures.txt): the inlier flag of
/// each closure, in file order. Empty if the file is absent or does not match.
std::vector<bool> read_closure_truth_flags(const fs::path& closures_file, std::size_t count) {
  const fs::path file = closures_file.parent_path() / "loop_closures_truth.txt";
  std::ifstream in(file);
  std::vector<bool> flags;
  if (!in) return flags;
  std::string line;
  while (std::getline(in, line)) {
    const std::size_t first = line.find_first_not_of(" \t\r");
    if (first == std::string::npos || line[first] == '#') continue;
    std::istringstream fields(line);
    std::vector<std::string> tokens;
    for (std::string t; fields >> t;) tokens.push_back(t);
    if (tokens.size() != 12) return {};
    flags.push_back(tokens.back() == "1");
  }
  if (flags.size() != count) return {};
  return flags;
}

RobotInput load_robot(const RobotRecording& recording, const fs::path& manifest_path) {
  RobotInput robot;
  robot.recording = recording;
  if (recording.groundtruth) robot.truth = read_tum_trajectory(*recording.groundtruth);
  if (recording.odometry) {
    robot.odometry = read_tum_trajectory(*recording.odometry);
  } else if (robot.truth) {
    spdlog::warn("robot {} has no odometry: its ground truth stands in for it", recording.id);
    robot.odometry = *robot.truth;
  } else {
    throw InputError(manifest_path,
                     "robot '" + recording.id + "' has neither odometry nor groundtruth");
  }
  robot.frames_odometry = poses_at_depth_stamps(recording, robot.odometry);
  if (robot.frames_odometry.empty()) {
    throw InputError(manifest_path,
                     "robot '" + recording.id + "': no depth frame has an odometry pose");
  }
  return robot;
}

}  // namespace

RunInputs load_run_inputs(const fs::path& dataset) {
  RunInputs inputs;
  inputs.manifest = load_dataset(dataset);
  const DatasetManifest& manifest = inputs.manifest;
  if (manifest.robots.empty()) {
    throw InputError(manifest.manifest_path, "the dataset has no robots");
  }
  for (const RobotRecording& recording : manifest.robots) {
    inputs.robots.push_back(load_robot(recording, manifest.manifest_path));
  }
  if (manifest.loop_closures) {
    inputs.closures = read_numbered_closures(*manifest.loop_closures);
    inputs.closure_truth =
        read_closure_truth_flags(*manifest.loop_closures, inputs.closures.size());
  }
  return inputs;
}

}  // namespace mm::pipeline
