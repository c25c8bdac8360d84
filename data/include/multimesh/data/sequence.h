#pragma once
// Streaming a robot's TUM RGB-D sequence from disk, one frame at a time.

#include <cstddef>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "multimesh/data/dataset.h"
#include "multimesh/data/frame.h"
#include "multimesh/data/trajectory.h"

namespace mm {

/// A line of depth.txt or rgb.txt.
struct ImageEntry {
  double timestamp = 0;
  std::string relative_path;
};

/// Reads a `timestamp path` list; '#' starts a comment. Throws InputError (file:line) on a
/// malformed line, and on unsorted or duplicate timestamps.
std::vector<ImageEntry> read_image_list(const std::filesystem::path& file);

/// For each depth entry, the index of the colour entry nearest in time if within `max_dt` seconds.
std::vector<std::optional<std::size_t>> associate(const std::vector<ImageEntry>& depth,
                                                  const std::vector<ImageEntry>& color,
                                                  double max_dt = 0.02);

/// Yields a recording's frames in depth.txt order with their pose from a trajectory, reading images
/// only when asked. Frames with no pose (outside the trajectory, or in a gap) are skipped and
/// counted; a missing or unreadable image, or a depth image of the wrong size or bit depth, throws
/// InputError naming the frame and the file (a recording that names a file it lacks is broken).
/// A colour image of another size than its depth image is kept (counted in
/// color_size_mismatches()).
class SequenceReader {
 public:
  struct Options {
    bool load_color = true;
    std::size_t every = 1;       ///< keep one depth frame in `every`
    std::size_t max_frames = 0;  ///< 0 = all
  };

  SequenceReader(const RobotRecording& robot, Trajectory poses, Options options);
  /// Every frame, with no pose (identity): for the front end, which estimates the poses.
  SequenceReader(const RobotRecording& robot, Options options);

  /// Next usable frame, or false at the end.
  bool next(Frame& frame);

  /// next() in two halves, so that several threads can decode frames while one walks the list:
  /// which frame comes next, with its pose (cheap; not thread-safe; counts the skipped frames), and
  /// its images read and checked (the costly half; thread-safe), then note_loaded() in frame order.
  struct FrameToLoad {
    std::size_t index = 0;
    Pose pose = Pose::Identity();
  };
  std::optional<FrameToLoad> next_to_load();
  Frame load(const FrameToLoad& request) const;
  void note_loaded(const Frame& frame);

  std::size_t total_frames() const { return depth_.size(); }  ///< entries in depth.txt
  std::size_t frames_to_visit() const;                        ///< after `every` and `max_frames`
  std::size_t frames_skipped() const { return skipped_; }
  const std::vector<std::string>& skip_reasons() const { return skip_reasons_; }
  /// Frames yielded so far whose colour image differs in size from the depth image.
  std::size_t color_size_mismatches() const { return color_size_mismatches_; }

 private:
  void load_color(std::size_t index, Frame& frame) const;

  RobotRecording robot_;
  std::optional<Trajectory> poses_;  ///< empty: frames are not posed
  Options options_;
  std::vector<ImageEntry> depth_;
  std::vector<ImageEntry> color_;
  std::vector<std::optional<std::size_t>> color_of_depth_;
  std::size_t cursor_ = 0;
  std::size_t visited_ = 0;
  std::size_t skipped_ = 0;
  std::vector<std::string> skip_reasons_;
  std::size_t color_size_mismatches_ = 0;
};

}  // namespace mm
