#pragma once
// Progress of long work on stderr: items done, rate, time left; one line rewritten in place on a
// terminal, a line every few seconds otherwise (logs, CI).

#include <chrono>
#include <cstddef>
#include <string>

namespace mm {

class Progress {
 public:
  /// `total` may be 0 when unknown (no time-left estimate then).
  Progress(std::string label, std::size_t total, std::string unit = "frames");
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;

  void advance(std::size_t n = 1);
  /// Prints the final line; called by the destructor if not called before.
  void finish();
  double elapsed_seconds() const;

  /// Silences every Progress in the process (tests, --quiet).
  static void set_enabled(bool enabled);

 private:
  void print(bool final_line);

  std::string label_;
  std::string unit_;
  std::size_t total_;
  std::size_t done_ = 0;
  bool finished_ = false;
  bool tty_;
  std::chrono::steady_clock::time_point start_;
  std::chrono::steady_clock::time_point last_print_;
};

}  // namespace mm
