// loop_closures.txt (dataset-format.md): `robot_i stamp_i robot_j stamp_j tx ty tz qx qy qz qw`.
// Robot ids are not checked against a manifest here: the caller knows which robots exist.

#include <Eigen/Geometry>
#include <cstdio>

#include "line_reader.h"
#include "multimesh/data/dataset.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"

namespace mm {
namespace fs = std::filesystem;

namespace {

LoopClosure parse_closure(const detail::LineReader& reader,
                          const std::vector<std::string_view>& tokens) {
  if (tokens.size() != 11) {
    reader.fail(
        "expected 11 fields `robot_i stamp_i robot_j stamp_j tx ty tz qx qy qz qw`, found " +
        std::to_string(tokens.size()));
  }
  LoopClosure closure;
  closure.robot_i = std::string(tokens[0]);
  closure.stamp_i = reader.finite_number(tokens[1], "stamp_i");
  closure.robot_j = std::string(tokens[2]);
  closure.stamp_j = reader.finite_number(tokens[3], "stamp_j");
  static const char* const names[] = {"tx", "ty", "tz", "qx", "qy", "qz", "qw"};
  double v[7];
  for (int i = 0; i < 7; ++i) v[i] = reader.finite_number(tokens[4 + i], names[i]);
  if (!pose_from_tum(v[0], v[1], v[2], v[3], v[4], v[5], v[6], closure.T_ci_cj)) {
    reader.fail("zero quaternion (qx qy qz qw all 0): not a rotation");
  }
  return closure;
}

// An id with a blank or a leading '#' would not read back as the same fields.
void check_writable_id(const fs::path& file, const std::string& id) {
  const bool bad =
      id.empty() || id[0] == '#' || id.find_first_of(" \t\r\n\v\f") != std::string::npos;
  if (bad) throw OutputError(file, "robot id '" + id + "' cannot be written (blank, '#' or space)");
}

}  // namespace

std::vector<LoopClosure> read_loop_closures(const fs::path& file) {
  detail::LineReader reader(file);
  std::vector<LoopClosure> closures;
  std::vector<std::string_view> tokens;
  while (reader.next(tokens)) closures.push_back(parse_closure(reader, tokens));
  return closures;
}

void write_loop_closures(const fs::path& file, const std::vector<LoopClosure>& closures) {
  std::string text = "# robot_i stamp_i robot_j stamp_j tx ty tz qx qy qz qw\n";
  char numbers[320];
  for (const LoopClosure& c : closures) {
    check_writable_id(file, c.robot_i);
    check_writable_id(file, c.robot_j);
    const Eigen::Vector3d t = c.T_ci_cj.translation();
    const Eigen::Quaterniond q(c.T_ci_cj.linear());
    // Stamps as the trajectories write them; %.17g keeps every double of the pose exactly.
    std::snprintf(numbers, sizeof numbers, " %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n", t.x(),
                  t.y(), t.z(), q.x(), q.y(), q.z(), q.w());
    text += c.robot_i + " " + detail::format_stamp(c.stamp_i) + " " + c.robot_j + " " +
            detail::format_stamp(c.stamp_j) + numbers;
  }
  write_text_file_atomically(file, text);
}

}  // namespace mm
