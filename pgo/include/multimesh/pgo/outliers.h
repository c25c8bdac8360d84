#pragma once
// Seeded random outlier loop closures, for the robustness tests and benchmarks.

#include <cstdint>
#include <vector>

#include "multimesh/data/pose_graph.h"

namespace mm::pgo {

struct OutlierOptions {
  /// Outliers as a fraction of all loop closures after adding them: n_out / (n_out + n_loops)
  /// (n_loops counts inter-robot closures only when inter_robot_only).
  double fraction = 0.1;
  std::uint32_t seed = 1;
  /// Only between different robots (robust initialisation tests); otherwise any two poses that
  /// are not consecutive.
  bool inter_robot_only = false;
};

/// Appends random closures: two distinct random vertices, a uniformly random rotation, a
/// translation uniform in the cube of half-side the graph's extent / 4, and the information of a
/// randomly chosen existing loop closure (identity if there is none). `is_outlier` (optional)
/// gets one flag per edge of the result.
PoseGraph add_random_outliers(const PoseGraph& graph, const OutlierOptions& options,
                              std::vector<bool>* is_outlier = nullptr);

}  // namespace mm::pgo
