// Stage "load" (stages.h): the dataset's manifest, trajectories and loop closures.

#include <spdlog/spdlog.h>

#include <algorithm>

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
/// each closure, in file order. Empty if the file is absent or holds another number of closures.
std::vector<bool> read_closure_truth_flags(const fs::path& closures_file, std::size_t count) {
  const fs::path file = closures_file.parent_path() / "loop_closures_truth.txt";
  if (!fs::exists(file)) return {};
  std::vector<bool> flags = read_closure_truth(file);
  if (flags.size() == count) return flags;
  spdlog::warn("{}: {} closures, but {} in {}; the closures' truth is not used", file.string(),
               flags.size(), count, closures_file.string());
  return {};
}

RobotInput load_robot(const RobotRecording& recording, const FrontEndConfig& frontend,
                      const fs::path& manifest_path) {
  RobotInput robot;
  robot.recording = recording;
  // Ground truth is read for the evaluation only: it is never a pose source.
  if (recording.groundtruth) robot.truth = read_tum_trajectory(*recording.groundtruth);
  const OdometrySource source = frontend.odometry;
  if (source == OdometrySource::kRgbd) return robot;  // the front end tracks it
  if (source == OdometrySource::kAuto && !recording.odometry) return robot;
  if (!recording.odometry) {
    throw InputError(manifest_path,
                     "robot '" + recording.id + "' has no odometry, and " +
                         "frontend.odometry is '" +
                         (source == OdometrySource::kDataset ? "dataset" : "refine") +
                         "' (use auto or rgbd to track it from its images)");
  }
  Trajectory given = read_tum_trajectory(*recording.odometry);
  if (poses_at_depth_stamps(recording, given).empty()) {
    throw InputError(*recording.odometry,
                     "robot '" + recording.id + "': no depth frame has an odometry pose");
  }
  if (source != OdometrySource::kDataset) {
    robot.prior_odometry = std::move(given);  // the front end refines it
    return robot;
  }
  robot.odometry = std::move(given);
  robot.odometry_source = "dataset";
  robot.frames_odometry = poses_at_depth_stamps(recording, robot.odometry);
  return robot;
}

bool use_dataset_closures(const DatasetManifest& manifest, const FrontEndConfig& frontend) {
  switch (frontend.loop_closures) {
    case ClosureSource::kDetect:
      return false;
    case ClosureSource::kDataset:
    case ClosureSource::kBoth:
    case ClosureSource::kAuto:
      return bool(manifest.loop_closures);
  }
  return false;
}

}  // namespace

RunInputs load_run_inputs(const fs::path& dataset, const FrontEndConfig& frontend, int rank,
                          int ranks) {
  RunInputs inputs;
  inputs.manifest = load_dataset(dataset);
  const DatasetManifest& manifest = inputs.manifest;
  if (manifest.robots.empty()) {
    throw InputError(manifest.manifest_path, "the dataset has no robots");
  }
  const RankShare mine = share_of_rank(manifest.robots.size(), rank, ranks);
  for (std::size_t r = 0; r < manifest.robots.size(); ++r) {
    const RobotRecording& recording = manifest.robots[r];
    if (!mine.holds(r)) {
      inputs.robots.emplace_back().recording = recording;
    } else {
      inputs.robots.push_back(load_robot(recording, frontend, manifest.manifest_path));
    }
  }
  inputs.closures_source = "none";
  if (use_dataset_closures(manifest, frontend)) {
    inputs.closures_source = "dataset";
    inputs.closures = read_numbered_closures(*manifest.loop_closures);
    inputs.closure_truth =
        read_closure_truth_flags(*manifest.loop_closures, inputs.closures.size());
  }
  return inputs;
}

}  // namespace mm::pipeline
