#pragma once
// The side information of RGB-D odometry (odometry_stats.json, docs/odometry.md): per robot, each
// frame's tracking quality, and the segments the trajectory falls into where tracking failed.
// Consecutive frames of one segment are joined by an odometry edge; no edge crosses a break.

#include <cstddef>
#include <filesystem>
#include <string>
#include <vector>

namespace mm {

/// Why a frame was not tracked. A failed frame is left out of the trajectory: the next frame that
/// aligns to the last keyframe bridges the break, or, if none does soon enough, starts a new
/// segment (TrackingBreak).
enum class TrackingFailure {
  kNone,           ///< tracked
  kNoDepth,        ///< too few valid depth pixels to track at all (a blank or invalid frame)
  kTooFewInliers,  ///< the model and the frame share too little surface
  kLargeResidual,  ///< the aligned residual is far above the segment's own recent residuals
  kJump,           ///< the estimated motion is faster than the camera can move
};

/// "none", "no_depth", "too_few_inliers", "large_residual", "jump" (the file's spelling).
const char* tracking_failure_name(TrackingFailure failure);
/// Inverse of tracking_failure_name; throws InputError naming `context` for an unknown name.
TrackingFailure tracking_failure_from_name(const std::string& name, const std::string& context);

struct FrameTrackingQuality {
  std::size_t frame_index = 0;  ///< position in depth.txt
  double timestamp = 0;         ///< depth timestamp, seconds
  std::size_t segment = 0;      ///< 0-based; a failed frame belongs to the segment it starts
  bool keyframe = false;        ///< the frame became the reference that later frames track against
  bool in_trajectory = true;    ///< false for a frame left out (no usable depth)
  /// The depth image equals the previous frame's value for value: the recorder repeated it
  /// (a dropped frame). Held at the previous pose, not aligned; the other figures are 0.
  bool repeated = false;
  /// Not tracked (failure says why) but placed by the prior odometry's motion since the last
  /// placed frame (odometry refined from a dataset's own): in the trajectory, joined by an edge.
  bool from_prior = false;
  TrackingFailure failure = TrackingFailure::kNone;
  std::size_t samples = 0;     ///< frame pixels with a depth and a normal (finest level)
  std::size_t inliers = 0;     ///< of those, paired with the model at the last iteration
  double inlier_fraction = 0;  ///< inliers / samples
  double geometric_rms_m = 0;  ///< point-to-plane residual of the inliers, metres
  double photometric_rms = 0;  ///< intensity residual (0..1 scale) of the photometric pairs
  /// Smallest over largest eigenvalue of the final 6x6 information (geometric plus photometric,
  /// rotations scaled by the mean depth): near 0 when some motion is not observed.
  double conditioning = 0;
  double geometric_conditioning = 0;  ///< the same of the geometric term alone
  int iterations = 0;                 ///< Gauss-Newton steps over all pyramid levels
};

/// A run of frames joined by odometry edges, first to last (depth timestamps).
struct OdometrySegment {
  std::size_t first_frame = 0, last_frame = 0;  ///< frame indices (depth.txt positions)
  double first_stamp = 0, last_stamp = 0;
  std::size_t frames = 0;  ///< frames of the segment in the trajectory
};

/// Where tracking broke off: frames with no usable depth, or whose alignment failed, one run of
/// them. A break the tracker bridged (the first trackable frame after it aligned to the keyframe
/// before it, from a constant-velocity guess) stays inside one segment, an odometry edge across
/// it; so does one whose frames a prior odometry placed (a dataset's odometry being refined). One
/// neither bridged starts a new segment, and is left to loop closures.
struct TrackingBreak {
  std::size_t first_frame = 0;  ///< the first frame not tracked (depth.txt position)
  double first_stamp = 0;
  std::size_t frames_missing = 0;  ///< frames not tracked between the two sides
  bool bridged = false;
  /// "constant_velocity" (bridged by the tracker), "odometry_prior" (its frames placed by the
  /// prior odometry's motion), "none" (a new segment starts after it).
  std::string how = "none";
};

struct RobotOdometryStats {
  std::string robot;
  std::size_t frames = 0;           ///< frames read
  std::size_t failures = 0;         ///< frames whose failure is not kNone
  std::size_t repeated_frames = 0;  ///< frames whose depth repeated the previous frame's
  /// Frames left out because an image could not be read (named in a warning each).
  std::size_t unreadable_frames = 0;
  double seconds = 0;  ///< wall time of tracking (images loaded and tracked)
  /// How colour was used: "all_directions" (registered to depth, or not tested), "degenerate_
  /// directions" (set so, or found not registered by the colour test), "none" (no colour).
  std::string colour_use = "none";
  /// The colour test's median chi-square (docs/odometry.md); 0 where it did not run.
  double colour_pull_median = 0;
  std::vector<OdometrySegment> segments;
  std::vector<TrackingBreak> breaks;
  std::vector<FrameTrackingQuality> frame_quality;
};

struct OdometryStats {
  std::string dataset;  ///< the dataset's name
  std::vector<RobotOdometryStats> robots;
};

/// Written whole or not at all (JSON, docs/odometry.md). Throws OutputError.
void write_odometry_stats(const std::filesystem::path& file, const OdometryStats& stats);
/// Throws InputError naming the file (and the robot and frame) for a missing file, malformed JSON,
/// a missing field or an unknown failure name.
OdometryStats read_odometry_stats(const std::filesystem::path& file);

/// One robot's stats as the JSON the file holds for it, and back: the stats of a robot tracked by
/// another process of the run, sent as a message. Reading throws InputError naming `where`.
std::string robot_odometry_stats_text(const RobotOdometryStats& stats);
RobotOdometryStats robot_odometry_stats_from_text(const std::string& text,
                                                  const std::string& where);

}  // namespace mm
