#pragma once
// The machine's load average, printed before each side of a benchmark: on a shared machine a
// wall-clock ratio means little unless both sides ran with the cores to themselves.

#include <string>

namespace mm::bench {

/// The 1-minute load average (/proc/loadavg), or -1 if it cannot be read.
double one_minute_load();

/// Prints "load before <side>: 1-min 5-min 15-min" and remembers whether the 1-minute load was
/// above 1 (on 2 cores: another job held about a core while this side ran).
void print_load_before(const std::string& side);

/// After every side: "idle run" or a NOT IDLE line naming the highest 1-minute load seen, so that
/// a ratio taken under load is never mistaken for one taken on an idle machine.
void print_idle_verdict();

}  // namespace mm::bench
