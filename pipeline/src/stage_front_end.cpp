// Stage "front end" (stages.h): what a raw recording lacks, made from its own images. Each robot
// is tracked alone (odometry/); the robots meet in loop-closure detection (loops/).

#include <spdlog/spdlog.h>

#include "multimesh/data/error.h"
#include "multimesh/pipeline/stages.h"
#include "multimesh/pipeline/tracking_model.h"

namespace mm::pipeline {

bool needs_tracking(const RobotInput& robot) { return robot.odometry.empty(); }

odometry::OdometryResult track_robot(const RobotInput& robot, const FrontEndConfig& frontend) {
  return odometry::track_sequence(robot.recording, frontend.tracking,
                                  frontend.tracking_model
                                      ? make_tsdf_tracking_model(frontend.model, frontend.tracking)
                                      : nullptr,
                                  robot.prior_odometry ? &*robot.prior_odometry : nullptr);
}

void use_tracked_odometry(RobotInput& robot, odometry::OdometryResult result) {
  const RobotRecording& recording = robot.recording;
  if (result.trajectory.empty()) {
    throw InputError(recording.sequence_dir / "depth.txt",
                     "robot '" + recording.id +
                         "' has no odometry and none of its frames could be tracked (" +
                         std::to_string(result.stats.failures) + " tracking failures)");
  }
  robot.odometry = std::move(result.trajectory);
  robot.odometry_source = robot.prior_odometry ? "refined" : "rgbd";
  robot.segment_starts.clear();
  for (std::size_t s = 1; s < result.stats.segments.size(); ++s) {
    robot.segment_starts.push_back(result.stats.segments[s].first_stamp);
  }
  robot.odometry.set_segment_starts(robot.segment_starts);
  robot.frames_odometry = poses_at_depth_stamps(recording, robot.odometry);
  if (result.stats.segments.size() > 1) {
    spdlog::warn(
        "robot {}: {} tracking failures, {} odometry segments (no odometry edge joins two)",
        recording.id, result.stats.failures, result.stats.segments.size());
  }
  robot.tracking = std::move(result.stats);
}

bool needs_detection(const RunInputs& inputs, const FrontEndConfig& frontend) {
  switch (frontend.loop_closures) {
    case ClosureSource::kDataset:
      return false;
    case ClosureSource::kDetect:
    case ClosureSource::kBoth:
      return true;
    case ClosureSource::kAuto:
      return !inputs.manifest.loop_closures;
  }
  return false;
}

loops::RobotKeyframes robot_keyframes(const RobotInput& robot, const FrontEndConfig& frontend) {
  // The odometry only spaces the keyframes by motion; it is there for every robot by now.
  const Trajectory* odometry = robot.odometry.empty() ? nullptr : &robot.odometry;
  loops::RobotKeyframes keyframes =
      loops::extract_keyframes(robot.recording, odometry, frontend.keyframes);
  keyframes.segment_starts = robot.segment_starts;
  return keyframes;
}

void add_detected_closures(RunInputs& inputs, const loops::LoopDetection& detection) {
  for (const ClosureEvidence& e : detection.closures) {
    inputs.closures.push_back({e.closure, 0, e.information});
  }
  inputs.detection = detection.stats;
  inputs.detected_closures = detection.closures;
  inputs.closures_source = inputs.closures_source == "dataset" ? "both" : "detect";
  spdlog::info("loop detection: {} closures from {} candidates of {} keyframes",
               detection.closures.size(), detection.stats.candidates, detection.stats.keyframes);
}

}  // namespace mm::pipeline
