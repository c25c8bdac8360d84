// TUM trajectories: `timestamp tx ty tz qx qy qz qw` per line (dataset-format.md).

#include <Eigen/Geometry>
#include <cstdio>
#include <string>

#include "line_reader.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"

namespace mm {
namespace fs = std::filesystem;

namespace {

StampedPose parse_tum_line(const detail::LineReader& reader,
                           const std::vector<std::string_view>& tokens) {
  if (tokens.size() != 8) {
    reader.fail("expected 8 fields `timestamp tx ty tz qx qy qz qw`, found " +
                std::to_string(tokens.size()));
  }
  static const char* const names[] = {"timestamp", "tx", "ty", "tz", "qx", "qy", "qz", "qw"};
  double v[8];
  for (int i = 0; i < 8; ++i) v[i] = reader.finite_number(tokens[i], names[i]);
  StampedPose entry;
  entry.timestamp = v[0];
  if (!pose_from_tum(v[1], v[2], v[3], v[4], v[5], v[6], v[7], entry.pose)) {
    reader.fail("zero quaternion (qx qy qz qw all 0): not a rotation");
  }
  return entry;
}

}  // namespace

Trajectory read_tum_trajectory(const fs::path& file) {
  detail::LineReader reader(file);
  std::vector<StampedPose> poses;
  std::vector<std::string_view> tokens;
  std::size_t previous_line = 0;
  while (reader.next(tokens)) {
    StampedPose entry = parse_tum_line(reader, tokens);
    // Interpolation brackets a time by binary search: stamps must increase strictly. The message
    // names the previous entry's line too, so that the user sees both halves of the problem.
    if (!poses.empty()) {
      detail::fail_unless_increasing(reader, entry.timestamp, poses.back().timestamp,
                                     previous_line);
    }
    poses.push_back(std::move(entry));
    previous_line = reader.line_number();
  }
  return Trajectory(std::move(poses));
}

void write_tum_trajectory(const fs::path& file, const Trajectory& trajectory) {
  std::string text = "# timestamp tx ty tz qx qy qz qw\n";
  char line[256];
  for (const StampedPose& entry : trajectory.poses()) {
    const Eigen::Vector3d t = entry.pose.translation();
    const Eigen::Quaterniond q(entry.pose.linear());
    // Stamps in TUM's fixed-point style, exact for stamps of up to 9 decimals; %.17g round-trips
    // every double of the pose exactly.
    std::snprintf(line, sizeof line, "%.9f %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n",
                  entry.timestamp, t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w());
    text += line;
  }
  write_text_file_atomically(file, text);
}

}  // namespace mm
