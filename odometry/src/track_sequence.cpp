// A recording streamed from disk through the frame tracker, with progress and a timing line.

#include <spdlog/spdlog.h>

#include <exception>
#include <string>

#include "multimesh/data/error.h"
#include "multimesh/data/frame_prefetcher.h"
#include "multimesh/data/progress.h"
#include "multimesh/data/sequence.h"
#include "multimesh/data/stopwatch.h"
#include "multimesh/odometry/odometry.h"

namespace mm::odometry {

OdometryResult track_sequence(const RobotRecording& robot, const OdometryOptions& options,
                              std::shared_ptr<SurfaceModel> model, const Trajectory* prior) {
  options.check();
  const Stopwatch clock;
  SequenceReader reader(robot, SequenceReader::Options{});
  FrameTracker tracker(robot.camera, options, std::move(model));
  Progress progress("odometry " + robot.id, reader.frames_to_visit());
  // The next frames' PNGs are decoded on a thread of their own while this one is tracked:
  // decoding a 640 x 480 depth and colour pair costs about as much as tracking it.
  FramePrefetcher prefetcher(reader);
  std::string first_repeat;  // names the first repeated frame, for the summary
  std::size_t unreadable = 0;
  for (;;) {
    FramePrefetcher::Item item = prefetcher.next();
    if (item.error) {
      try {
        std::rethrow_exception(item.error);
      } catch (const InputError& e) {
        // As in fusion: one bad file must not cost the whole recording. The frame is left out
        // of the odometry, and the next one is tracked across the gap.
        spdlog::warn("skipped: {}", e.what());
        ++unreadable;
        progress.advance();
        continue;
      }
    }
    if (!item.have) break;
    const Frame& frame = item.frame;
    const FrameTrackingQuality q =
        tracker.track(frame, prior ? prior->at(frame.timestamp) : std::nullopt);
    if (q.failure != TrackingFailure::kNone) {
      spdlog::debug("robot {}: frame {} ({:.6f}, {}): tracking failed ({})", robot.id, frame.index,
                    frame.timestamp, frame.depth_path, tracking_failure_name(q.failure));
    }
    if (q.repeated && first_repeat.empty()) {
      first_repeat =
          fmt::format("frame {} ({:.6f}, {})", frame.index, frame.timestamp, frame.depth_path);
    }
    progress.advance();
  }
  progress.finish();
  OdometryResult result = tracker.result();
  result.stats.robot = robot.id;
  result.stats.unreadable_frames = unreadable;
  result.stats.seconds = clock.seconds();
  // One line per break, not per frame: a camera pressed against a cupboard loses a dozen.
  for (const TrackingBreak& b : result.stats.breaks) {
    if (b.how == "odometry_prior") {
      spdlog::info(
          "robot {}: tracking broke off for {} frames from frame {} ({:.6f}); placed by the "
          "dataset's odometry",
          robot.id, b.frames_missing, b.first_frame, b.first_stamp);
    } else if (b.bridged) {
      spdlog::info(
          "robot {}: tracking broke off for {} frames from frame {} ({:.6f}); bridged "
          "from the keyframe before it",
          robot.id, b.frames_missing, b.first_frame, b.first_stamp);
    } else {
      spdlog::warn(
          "robot {}: tracking broke off for {} frames from frame {} ({:.6f}) and was "
          "not bridged: a new odometry segment starts after it, for loop closures to join",
          robot.id, b.frames_missing, b.first_frame, b.first_stamp);
    }
  }
  if (!first_repeat.empty()) {
    // A recorder that drops frames repeats the last image; with stamps assigned at a fixed rate
    // the repeats also mean the stamps are not the capture times.
    spdlog::warn(
        "robot {}: {} depth frames repeat the frame before value for value, e.g. {}: held at the "
        "previous pose (did the recorder drop frames?)",
        robot.id, result.stats.repeated_frames, first_repeat);
  }
  return result;
}

}  // namespace mm::odometry
