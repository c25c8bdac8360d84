// The loop detector's side file (docs/loops.md): one closure per line, in loop_closures.txt's
// order, `robot_i stamp_i robot_j stamp_j inliers score overlap rms I00 I01 ... I55` (upper
// triangle of the information, row by row).

#include <cstdio>

#include "line_reader.h"
#include "multimesh/data/closure_evidence.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"

namespace mm {
namespace fs = std::filesystem;

namespace {

constexpr std::size_t kFields = 8 + 21;

ClosureEvidence parse_evidence(const detail::LineReader& reader,
                               const std::vector<std::string_view>& tokens) {
  if (tokens.size() != kFields) {
    reader.fail("expected " + std::to_string(kFields) +
                " fields `robot_i stamp_i robot_j stamp_j inliers score overlap rms` and 21 "
                "information entries, found " +
                std::to_string(tokens.size()));
  }
  ClosureEvidence e;
  e.closure.robot_i = std::string(tokens[0]);
  e.closure.stamp_i = reader.finite_number(tokens[1], "stamp_i");
  e.closure.robot_j = std::string(tokens[2]);
  e.closure.stamp_j = reader.finite_number(tokens[3], "stamp_j");
  e.inliers = reader.unsigned_integer(tokens[4], "inliers");
  e.score = reader.finite_number(tokens[5], "score");
  e.overlap = reader.finite_number(tokens[6], "overlap");
  e.rms = reader.finite_number(tokens[7], "rms");
  std::size_t k = 8;
  for (int r = 0; r < 6; ++r) {
    for (int c = r; c < 6; ++c) {
      e.information(r, c) = e.information(c, r) = reader.finite_number(tokens[k++], "information");
    }
  }
  return e;
}

}  // namespace

void write_closure_evidence(const fs::path& file, const std::vector<ClosureEvidence>& closures) {
  std::string text =
      "# robot_i stamp_i robot_j stamp_j inliers score overlap rms information(upper triangle, "
      "row by row; translation then rotation)\n";
  char number[64];
  for (const ClosureEvidence& e : closures) {
    // Stamps as loop_closures.txt writes them, so the two files' lines pair up exactly.
    text += e.closure.robot_i + " " + detail::format_stamp(e.closure.stamp_i) + " " +
            e.closure.robot_j + " " + detail::format_stamp(e.closure.stamp_j) + " " +
            std::to_string(e.inliers);
    for (double v : {e.score, e.overlap, e.rms}) {
      std::snprintf(number, sizeof number, " %.9g", v);
      text += number;
    }
    for (int r = 0; r < 6; ++r) {
      for (int c = r; c < 6; ++c) {
        std::snprintf(number, sizeof number, " %.17g", e.information(r, c));
        text += number;
      }
    }
    text += "\n";
  }
  write_text_file_atomically(file, text);
}

std::vector<ClosureEvidence> read_closure_evidence(const fs::path& file) {
  detail::LineReader reader(file);
  std::vector<ClosureEvidence> closures;
  std::vector<std::string_view> tokens;
  while (reader.next(tokens)) closures.push_back(parse_evidence(reader, tokens));
  return closures;
}

}  // namespace mm
