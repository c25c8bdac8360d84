// A robot's TUM RGB-D sequence (dataset-format.md), streamed one frame at a time so that a long
// recording never sits in memory.

#include "multimesh/data/sequence.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "line_reader.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/undistortion.h"

namespace mm {
namespace fs = std::filesystem;

std::vector<ImageEntry> read_image_list(const fs::path& file) {
  detail::LineReader reader(file);
  std::vector<ImageEntry> entries;
  std::vector<std::string_view> tokens;
  std::size_t previous_line = 0;
  while (reader.next(tokens)) {
    if (tokens.size() != 2) {
      reader.fail("expected 2 fields `timestamp relative/path`, found " +
                  std::to_string(tokens.size()));
    }
    ImageEntry entry{reader.finite_number(tokens[0], "timestamp"), std::string(tokens[1])};
    // Association and trajectory look-ups assume time order; a shuffled list is a broken export.
    if (!entries.empty()) {
      detail::fail_unless_increasing(reader, entry.timestamp, entries.back().timestamp,
                                     previous_line);
    }
    entries.push_back(std::move(entry));
    previous_line = reader.line_number();
  }
  return entries;
}

std::vector<std::optional<std::size_t>> associate(const std::vector<ImageEntry>& depth,
                                                  const std::vector<ImageEntry>& color,
                                                  double max_dt) {
  // Colour indices in time order (a stable sort, so equal stamps keep file order): each depth
  // stamp then finds its two neighbours by binary search, O((n + m) log m) in all.
  std::vector<std::size_t> order(color.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return color[a].timestamp < color[b].timestamp;
  });
  std::vector<std::optional<std::size_t>> result(depth.size());
  for (std::size_t i = 0; i < depth.size(); ++i) {
    const double t = depth[i].timestamp;
    const auto after =
        std::lower_bound(order.begin(), order.end(), t,
                         [&](std::size_t c, double s) { return color[c].timestamp < s; });
    std::optional<std::size_t> best;
    double best_dt = max_dt;
    // The earlier neighbour first: on a tie it wins, as `<=` keeps it and `<` refuses the later.
    if (after != order.begin() && t - color[*(after - 1)].timestamp <= best_dt) {
      best = *(after - 1);
      best_dt = t - color[*best].timestamp;
    }
    if (after != order.end()) {
      const double dt = color[*after].timestamp - t;
      if (best ? dt < best_dt : dt <= best_dt) best = *after;
    }
    result[i] = best;
  }
  return result;
}

SequenceReader::SequenceReader(const RobotRecording& robot, Trajectory poses, Options options)
    : SequenceReader(robot, options) {
  poses_ = std::move(poses);
}

SequenceReader::SequenceReader(const RobotRecording& robot, Options options)
    : robot_(robot), options_(options) {
  if (options_.every == 0) options_.every = 1;
  depth_ = read_image_list(robot_.sequence_dir / "depth.txt");
  const fs::path rgb_list = robot_.sequence_dir / "rgb.txt";
  std::error_code ec;
  // rgb.txt is optional (dataset-format.md): without it frames simply have no colour.
  if (options_.load_color && fs::exists(rgb_list, ec)) color_ = read_image_list(rgb_list);
  color_of_depth_ = associate(depth_, color_);
}

std::size_t SequenceReader::frames_to_visit() const {
  // Entries 0, every, 2*every, ... of depth.txt; max_frames caps the entries visited (not the
  // frames yielded), so that this count is known before reading and can drive a Progress.
  const std::size_t strided = (depth_.size() + options_.every - 1) / options_.every;
  return options_.max_frames > 0 ? std::min(strided, options_.max_frames) : strided;
}

namespace {

std::string describe_frame(std::size_t index, const ImageEntry& entry) {
  return "frame " + std::to_string(index) + " (" + detail::format_stamp(entry.timestamp) + ", " +
         entry.relative_path + ")";
}

std::string size_text(int width, int height) {
  return std::to_string(width) + "x" + std::to_string(height);
}

// The image readers name the file; a sequence's user also needs the frame to find it in depth.txt.
template <typename Read>
auto read_frame_image(const fs::path& list, std::size_t index, const ImageEntry& entry, Read read) {
  try {
    return read();
  } catch (const InputError& e) {
    throw InputError(list, describe_frame(index, entry) + ": " + e.what());
  }
}

}  // namespace

bool SequenceReader::next(Frame& frame) {
  const std::optional<FrameToLoad> request = next_to_load();
  if (!request) return false;
  frame = load(*request);
  note_loaded(frame);
  return true;
}

std::optional<SequenceReader::FrameToLoad> SequenceReader::next_to_load() {
  while (cursor_ < depth_.size() && visited_ < frames_to_visit()) {
    const std::size_t index = cursor_;
    cursor_ += options_.every;
    ++visited_;
    const ImageEntry& entry = depth_[index];
    const std::optional<Pose> pose =
        poses_ ? poses_->at(entry.timestamp) : std::optional<Pose>(Pose::Identity());
    if (!pose) {
      ++skipped_;
      skip_reasons_.push_back(
          describe_frame(index, entry) +
          fmt::format(": no pose (outside the trajectory's time span or in a gap "
                      "> {} s)",
                      Trajectory::kMaxInterpolationGap));
      continue;
    }
    return FrameToLoad{index, *pose};
  }
  return std::nullopt;
}

Frame SequenceReader::load(const FrameToLoad& request) const {
  const fs::path depth_list = robot_.sequence_dir / "depth.txt";
  const std::size_t index = request.index;
  const ImageEntry& entry = depth_.at(index);
  Frame frame;
  frame.index = index;
  frame.timestamp = entry.timestamp;
  frame.depth_path = entry.relative_path;
  frame.T_world_camera = request.pose;
  frame.depth = read_frame_image(depth_list, index, entry,
                                 [&] { return read_depth_frame(robot_, entry.relative_path); });
  if (frame.depth.width != robot_.camera.width || frame.depth.height != robot_.camera.height) {
    throw InputError(depth_list, describe_frame(index, entry) + ": depth image " +
                                     (robot_.sequence_dir / entry.relative_path).string() + " is " +
                                     size_text(frame.depth.width, frame.depth.height) +
                                     ", the camera is " +
                                     size_text(robot_.camera.width, robot_.camera.height));
  }
  load_color(index, frame);
  return frame;
}

void SequenceReader::note_loaded(const Frame& frame) {
  if (!frame.color) return;
  if (frame.color->width == frame.depth.width && frame.color->height == frame.depth.height) return;
  // Kept: some datasets (Kinect v1 7-Scenes) record colour at another size or unregistered; the
  // consumer decides whether to use it. Counted, and said once, so it is not a surprise.
  if (color_size_mismatches_++ == 0) {
    const ImageEntry& entry = color_[*color_of_depth_[frame.index]];
    spdlog::warn("{}: {}: colour image {} is {}, its depth image is {} (kept; counted)",
                 (robot_.sequence_dir / "rgb.txt").string(),
                 describe_frame(*color_of_depth_[frame.index], entry), entry.relative_path,
                 size_text(frame.color->width, frame.color->height),
                 size_text(frame.depth.width, frame.depth.height));
  }
}

void SequenceReader::load_color(std::size_t index, Frame& frame) const {
  frame.color.reset();
  const std::optional<std::size_t> c = color_of_depth_[index];
  if (!c) return;
  const ImageEntry& entry = color_[*c];
  frame.color = read_frame_image(robot_.sequence_dir / "rgb.txt", *c, entry,
                                 [&] { return read_color_frame(robot_, entry.relative_path); });
}

}  // namespace mm
