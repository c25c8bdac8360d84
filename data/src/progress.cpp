#include "multimesh/data/progress.h"

#include <unistd.h>

#include <atomic>
#include <cstdio>

namespace mm {
namespace {
std::atomic<bool> g_enabled{true};
constexpr double kLogIntervalSeconds = 5.0;  // when stderr is a file or pipe
constexpr double kTerminalIntervalSeconds = 0.2;
}  // namespace

Progress::Progress(std::string label, std::size_t total, std::string unit)
    : label_(std::move(label)),
      unit_(std::move(unit)),
      total_(total),
      tty_(isatty(fileno(stderr)) != 0),
      start_(std::chrono::steady_clock::now()),
      last_print_(start_) {}

Progress::~Progress() { finish(); }

void Progress::set_enabled(bool enabled) { g_enabled = enabled; }

double Progress::elapsed_seconds() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

void Progress::advance(std::size_t n) {
  done_ += n;
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - last_print_).count();
  if (since >= (tty_ ? kTerminalIntervalSeconds : kLogIntervalSeconds)) {
    last_print_ = now;
    print(false);
  }
}

void Progress::finish() {
  if (finished_) return;
  finished_ = true;
  print(true);
}

void Progress::print(bool final_line) {
  if (!g_enabled) return;
  const double elapsed = elapsed_seconds();
  const double rate = elapsed > 0 ? done_ / elapsed : 0.0;
  char eta[32] = "";
  if (!final_line && total_ > 0 && rate > 0 && done_ < total_) {
    std::snprintf(eta, sizeof eta, ", %.0f s left", (total_ - done_) / rate);
  }
  char count[48];
  if (total_ > 0) {
    std::snprintf(count, sizeof count, "%zu/%zu", done_, total_);
  } else {
    std::snprintf(count, sizeof count, "%zu", done_);
  }
  std::fprintf(stderr, "%s%s: %s %s, %.1f %s/s%s%s", tty_ ? "\r\033[K" : "", label_.c_str(), count,
               unit_.c_str(), rate, unit_.c_str(), eta,
               final_line ? (", " + std::to_string(elapsed).substr(0, 6) + " s\n").c_str()
                          : (tty_ ? "" : "\n"));
  std::fflush(stderr);
}

}  // namespace mm
