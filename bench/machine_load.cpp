#include "machine_load.h"

#include <algorithm>
#include <cstdio>
#include <fstream>

namespace mm::bench {
namespace {

double highest_load_seen = -1;

struct LoadAverage {
  double one = -1, five = -1, fifteen = -1;
};

LoadAverage read_load() {
  LoadAverage load;
  std::ifstream in("/proc/loadavg");
  in >> load.one >> load.five >> load.fifteen;
  return load;
}

}  // namespace

double one_minute_load() { return read_load().one; }

void print_load_before(const std::string& side) {
  const LoadAverage load = read_load();
  highest_load_seen = std::max(highest_load_seen, load.one);
  std::printf("  load before %s: %.2f %.2f %.2f\n", side.c_str(), load.one, load.five,
              load.fifteen);
  std::fflush(stdout);
}

void print_idle_verdict() {
  if (highest_load_seen > 1.0) {
    std::printf(
        "NOT IDLE: the 1-minute load reached %.2f before a side (above 1 on this machine's "
        "cores): the time ratios measure the machine as much as the code\n",
        highest_load_seen);
  } else {
    std::printf("idle run: the 1-minute load stayed at or below 1 before every side (%.2f)\n",
                highest_load_seen);
  }
  std::fflush(stdout);
}

}  // namespace mm::bench
