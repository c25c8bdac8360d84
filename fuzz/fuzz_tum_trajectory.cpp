// TUM trajectories (`timestamp tx ty tz qx qy qz qw`): odometry and ground truth of each robot.

#include <cmath>

#include "fuzz_input.h"
#include "multimesh/data/io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = mm::fuzz::write_input("trajectory.txt", data, size);
  mm::fuzz::expect_result_or_input_error([&] {
    const mm::Trajectory trajectory = mm::read_tum_trajectory(file);
    const auto& poses = trajectory.poses();
    for (std::size_t i = 0; i < poses.size(); ++i) {
      MM_FUZZ_CHECK(std::isfinite(poses[i].timestamp));
      MM_FUZZ_CHECK(i == 0 || poses[i].timestamp > poses[i - 1].timestamp);
      MM_FUZZ_CHECK(poses[i].pose.matrix().allFinite());
      const Eigen::Matrix3d r = poses[i].pose.linear();
      MM_FUZZ_CHECK((r.transpose() * r - Eigen::Matrix3d::Identity()).norm() < 1e-6);
    }
  });
  return 0;
}
