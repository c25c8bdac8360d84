// A recording streamed from disk through the frame tracker, with progress and a timing line.

#include <spdlog/spdlog.h>

#include "multimesh/data/progress.h"
#include "multimesh/data/sequence.h"
#include "multimesh/data/stopwatch.h"
#include "multimesh/odometry/odometry.h"

namespace mm::odometry {

OdometryResult track_sequence(const RobotRecording& robot, const OdometryOptions& options) {
  options.check();
  const Stopwatch clock;
  SequenceReader reader(robot, SequenceReader::Options{});
  FrameTracker tracker(robot.camera, options);
  Progress progress("odometry " + robot.id, reader.frames_to_visit());
  Frame frame;
  while (reader.next(frame)) {
    const FrameTrackingQuality q = tracker.track(frame);
    if (q.failure != TrackingFailure::kNone) {
      spdlog::warn("robot {}: frame {} ({:.6f}, {}): tracking failed ({}); segment {} starts {}",
                   robot.id, frame.index, frame.timestamp, frame.depth_path,
                   tracking_failure_name(q.failure), q.segment,
                   q.in_trajectory ? "here" : "at the next usable frame");
    }
    progress.advance();
  }
  progress.finish();
  OdometryResult result = tracker.result();
  result.stats.robot = robot.id;
  result.stats.seconds = clock.seconds();
  return result;
}

}  // namespace mm::odometry
