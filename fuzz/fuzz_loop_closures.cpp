// loop_closures.txt (`robot_i stamp_i robot_j stamp_j tx ty tz qx qy qz qw`).

#include <cmath>

#include "fuzz_input.h"
#include "multimesh/data/dataset.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = mm::fuzz::write_input("loop_closures.txt", data, size);
  mm::fuzz::expect_result_or_input_error([&] {
    for (const mm::LoopClosure& closure : mm::read_loop_closures(file)) {
      MM_FUZZ_CHECK(!closure.robot_i.empty() && !closure.robot_j.empty());
      MM_FUZZ_CHECK(std::isfinite(closure.stamp_i) && std::isfinite(closure.stamp_j));
      MM_FUZZ_CHECK(closure.T_ci_cj.matrix().allFinite());
    }
  });
  return 0;
}
