#pragma once
// Private to data/: reads a whitespace-separated text format line by line, so that every text
// reader (trajectories, image lists, loop closures, g2o) reports errors as `file:line: ...` the
// same way.

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

namespace mm::detail {

class LineReader {
 public:
  /// Throws InputError if the file does not exist or cannot be opened.
  explicit LineReader(const std::filesystem::path& file);

  /// The tokens of the next line that is neither blank nor a comment (a token starting with '#'
  /// starts a comment to the end of the line); false at the end of the file. The views stay valid
  /// until the next call.
  bool next(std::vector<std::string_view>& tokens);

  const std::filesystem::path& file() const { return file_; }
  /// 1-based number of the line last returned by next().
  std::size_t line_number() const { return line_number_; }

  /// Throws InputError `file:line: message`.
  [[noreturn]] void fail(const std::string& message) const;

  /// Parses a whole token as a double (NaN and infinity are accepted here; callers that need
  /// finite values check); fails naming `what` otherwise.
  double number(std::string_view token, const char* what) const;
  /// Like number(), and fails on NaN or infinity.
  double finite_number(std::string_view token, const char* what) const;
  /// Parses a whole token as an unsigned 64-bit integer.
  std::uint64_t unsigned_integer(std::string_view token, const char* what) const;

 private:
  std::filesystem::path file_;
  std::ifstream in_;
  std::string line_;
  std::size_t line_number_ = 0;
};

/// A timestamp as written in our files (%.9f), for messages.
std::string format_stamp(double seconds);

/// Fails at the reader's line with "duplicate" or "unsorted timestamp", naming `previous_line`,
/// unless `stamp > previous_stamp`.
void fail_unless_increasing(const LineReader& reader, double stamp, double previous_stamp,
                            std::size_t previous_line);

}  // namespace mm::detail
