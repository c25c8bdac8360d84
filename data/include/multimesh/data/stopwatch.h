#pragma once
// Wall-clock time of a piece of work, for stage timings and progress reports.

#include <chrono>

namespace mm {

/// Starts when constructed; `seconds()` is the wall time since then (or since `restart()`).
class Stopwatch {
 public:
  Stopwatch() : start_(Clock::now()) {}
  void restart() { start_ = Clock::now(); }
  double seconds() const { return std::chrono::duration<double>(Clock::now() - start_).count(); }

 private:
  using Clock = std::chrono::steady_clock;
  Clock::time_point start_;
};

}  // namespace mm
