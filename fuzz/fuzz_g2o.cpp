// g2o pose graphs (VERTEX_SE3:QUAT / EDGE_SE3:QUAT).

#include "fuzz_input.h"
#include "multimesh/data/io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const auto file = mm::fuzz::write_input("graph.g2o", data, size);
  mm::fuzz::expect_result_or_input_error([&] {
    const mm::PoseGraph graph = mm::read_g2o({file});
    for (const auto& [key, pose] : graph.vertices) MM_FUZZ_CHECK(pose.matrix().allFinite());
    for (const mm::PoseGraphEdge& edge : graph.edges) {
      MM_FUZZ_CHECK(edge.measurement.matrix().allFinite());
      MM_FUZZ_CHECK(edge.information.allFinite());
      // The back end takes a Cholesky factor of every information matrix.
      MM_FUZZ_CHECK(edge.information.llt().info() == Eigen::Success);
    }
  });
  return 0;
}
