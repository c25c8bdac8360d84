#include "line_reader.h"

#include <charconv>
#include <cmath>
#include <cstdio>

#include "multimesh/data/error.h"

namespace mm::detail {

namespace {

bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

void split(const std::string& line, std::vector<std::string_view>& tokens) {
  tokens.clear();
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && is_space(line[i])) ++i;
    if (i == line.size() || line[i] == '#') return;  // the rest of the line is a comment
    const std::size_t start = i;
    while (i < line.size() && !is_space(line[i])) ++i;
    tokens.emplace_back(line.data() + start, i - start);
  }
}

std::string quoted(std::string_view token) { return "'" + std::string(token) + "'"; }

}  // namespace

LineReader::LineReader(const std::filesystem::path& file) : file_(file) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(file, ec)) throw InputError(file, "file not found");
  in_.open(file, std::ios::binary);
  if (!in_) throw InputError(file, "cannot open the file for reading");
}

bool LineReader::next(std::vector<std::string_view>& tokens) {
  while (std::getline(in_, line_)) {
    ++line_number_;
    split(line_, tokens);
    if (!tokens.empty()) return true;
  }
  if (in_.bad()) throw InputError(file_, line_number_ + 1, "read error");
  tokens.clear();
  return false;
}

void LineReader::fail(const std::string& message) const {
  throw InputError(file_, line_number_, message);
}

double LineReader::number(std::string_view token, const char* what) const {
  // from_chars rejects a leading '+', which some writers emit; skip it (but not "+-1").
  std::string_view digits = token;
  if (digits.size() > 1 && digits[0] == '+' && digits[1] != '-') digits.remove_prefix(1);
  double value = 0;
  const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), value);
  if (ec == std::errc::result_out_of_range)
    fail(std::string(what) + " is out of range: " + quoted(token));
  if (ec != std::errc() || end != digits.data() + digits.size()) {
    fail(std::string(what) + " is not a number: " + quoted(token));
  }
  return value;
}

double LineReader::finite_number(std::string_view token, const char* what) const {
  const double value = number(token, what);
  if (!std::isfinite(value)) fail(std::string(what) + " is not finite: " + quoted(token));
  return value;
}

std::uint64_t LineReader::unsigned_integer(std::string_view token, const char* what) const {
  std::uint64_t value = 0;
  const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
  if (ec == std::errc::result_out_of_range) {
    fail(std::string(what) + " does not fit in 64 bits: " + quoted(token));
  }
  if (ec != std::errc() || end != token.data() + token.size()) {
    fail(std::string(what) + " is not a non-negative integer: " + quoted(token));
  }
  return value;
}

std::string format_stamp(double seconds) {
  char text[64];
  std::snprintf(text, sizeof text, "%.9f", seconds);
  return text;
}

void fail_unless_increasing(const LineReader& reader, double stamp, double previous_stamp,
                            std::size_t previous_line) {
  if (stamp > previous_stamp) return;
  reader.fail(std::string(stamp == previous_stamp ? "duplicate" : "unsorted") + " timestamp " +
              format_stamp(stamp) + " (line " + std::to_string(previous_line) + " has " +
              format_stamp(previous_stamp) + "): timestamps must increase");
}

}  // namespace mm::detail
