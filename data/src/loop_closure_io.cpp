// loop_closures.txt (dataset-format.md): `robot_i stamp_i robot_j stamp_j tx ty tz qx qy qz qw`,
// and its synthetic side file loop_closures_truth.txt, the same fields and an inlier flag. Robot
// ids are not checked against a manifest here: the caller knows which robots exist.

#include <Eigen/Geometry>
#include <cstdio>

#include "line_reader.h"
#include "multimesh/data/dataset.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"

namespace mm {
namespace fs = std::filesystem;

namespace {

constexpr const char* kClosureFields = "robot_i stamp_i robot_j stamp_j tx ty tz qx qy qz qw";

/// The closure in the first 11 tokens of the reader's current line.
LoopClosure parse_closure(const detail::LineReader& reader,
                          const std::vector<std::string_view>& tokens) {
  LoopClosure closure;
  closure.line = reader.line_number();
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

void fail_unless_fields(const detail::LineReader& reader,
                        const std::vector<std::string_view>& tokens, std::size_t count,
                        const std::string& fields) {
  if (tokens.size() == count) return;
  reader.fail("expected " + std::to_string(count) + " fields `" + fields + "`, found " +
              std::to_string(tokens.size()));
}

// An id with a blank or a leading '#' would not read back as the same fields.
void check_writable_id(const fs::path& file, const std::string& id) {
  const bool bad =
      id.empty() || id[0] == '#' || id.find_first_of(" \t\r\n\v\f") != std::string::npos;
  if (bad) throw OutputError(file, "robot id '" + id + "' cannot be written (blank, '#' or space)");
}

/// `robot_i stamp_i robot_j stamp_j tx ty tz qx qy qz qw`, no newline: stamps as the
/// trajectories write them; %.17g keeps every double of the pose exactly.
std::string closure_fields(const fs::path& file, const LoopClosure& c) {
  check_writable_id(file, c.robot_i);
  check_writable_id(file, c.robot_j);
  const Eigen::Vector3d t = c.T_ci_cj.translation();
  const Eigen::Quaterniond q(c.T_ci_cj.linear());
  char numbers[320];
  std::snprintf(numbers, sizeof numbers, " %.17g %.17g %.17g %.17g %.17g %.17g %.17g", t.x(), t.y(),
                t.z(), q.x(), q.y(), q.z(), q.w());
  return c.robot_i + " " + detail::format_stamp(c.stamp_i) + " " + c.robot_j + " " +
         detail::format_stamp(c.stamp_j) + numbers;
}

}  // namespace

std::vector<LoopClosure> read_loop_closures(const fs::path& file) {
  detail::LineReader reader(file);
  std::vector<LoopClosure> closures;
  std::vector<std::string_view> tokens;
  while (reader.next(tokens)) {
    fail_unless_fields(reader, tokens, 11, kClosureFields);
    closures.push_back(parse_closure(reader, tokens));
  }
  return closures;
}

void write_loop_closures(const fs::path& file, const std::vector<LoopClosure>& closures) {
  std::string text = std::string("# ") + kClosureFields + "\n";
  for (const LoopClosure& c : closures) text += closure_fields(file, c) + "\n";
  write_text_file_atomically(file, text);
}

std::vector<ClosureTruth> read_closure_truth_records(const fs::path& file) {
  detail::LineReader reader(file);
  std::vector<ClosureTruth> records;
  std::vector<std::string_view> tokens;
  while (reader.next(tokens)) {
    fail_unless_fields(reader, tokens, 12, std::string(kClosureFields) + " inlier");
    ClosureTruth record;
    record.truth = parse_closure(reader, tokens);
    if (tokens[11] != "0" && tokens[11] != "1") {
      reader.fail("inlier must be 1 or 0, found '" + std::string(tokens[11]) + "'");
    }
    record.inlier = tokens[11] == "1";
    records.push_back(record);
  }
  return records;
}

std::vector<bool> read_closure_truth(const fs::path& file) {
  std::vector<bool> inliers;
  for (const ClosureTruth& record : read_closure_truth_records(file)) {
    inliers.push_back(record.inlier);
  }
  return inliers;
}

void write_closure_truth(const fs::path& file, const std::vector<ClosureTruth>& closures) {
  std::string text =
      "# The truth about loop_closures.txt, line by line: the TRUE T_ci_cj and whether the\n"
      "# measured pose is an inlier (1: true pose plus small noise) or an outlier (0: wrong).\n"
      "# " +
      std::string(kClosureFields) + " inlier\n";
  for (const ClosureTruth& c : closures) {
    text += closure_fields(file, c.truth) + (c.inlier ? " 1\n" : " 0\n");
  }
  write_text_file_atomically(file, text);
}

}  // namespace mm
