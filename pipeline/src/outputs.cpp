#include "outputs.h"

#include "multimesh/data/closure_evidence.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/odometry_stats.h"

namespace mm::pipeline {
namespace fs = std::filesystem;

void create_folder(const fs::path& dir) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) throw OutputError(dir, "cannot create the folder: " + ec.message());
}

void make_empty_folder(const fs::path& dir) {
  std::error_code ec;
  fs::remove_all(dir, ec);
  if (!ec) fs::create_directories(dir, ec);
  if (ec) throw OutputError(dir, "cannot make an empty folder: " + ec.message());
}

void write_mesh_formats(const fs::path& stem, const TriangleMesh& mesh,
                        const OutputConfig& config) {
  if (config.ply) write_mesh(fs::path(stem.string() + ".ply"), mesh);
  if (config.obj) write_mesh(fs::path(stem.string() + ".obj"), mesh);
}

void write_robot_mesh(const fs::path& stem, const TriangleMesh& mesh, const OutputConfig& config) {
  write_mesh(fs::path(stem.string() + (config.ply ? ".ply" : ".obj")), mesh);
}

void write_front_end_outputs(const fs::path& out, const RunInputs& inputs) {
  OdometryStats stats;
  stats.dataset = inputs.manifest.name;
  for (const RobotInput& robot : inputs.robots) {
    if (!robot.tracking) continue;
    create_folder(out / "odometry");
    write_tum_trajectory(out / "odometry" / (robot.recording.id + ".txt"), robot.odometry);
    stats.robots.push_back(*robot.tracking);
  }
  if (!stats.robots.empty()) write_odometry_stats(out / "odometry" / "odometry_stats.json", stats);
  if (!inputs.detection) return;
  std::vector<LoopClosure> detected;
  for (const ClosureEvidence& e : inputs.detected_closures) detected.push_back(e.closure);
  write_loop_closures(out / "loop_closures_detected.txt", detected);
  write_closure_evidence(out / "loop_closures_detected_info.txt", inputs.detected_closures);
}

void write_back_end_outputs(const fs::path& out, const RunInputs& inputs,
                            const BackEndResult& back_end,
                            const std::vector<RobotCorrection>& corrections) {
  create_folder(out / "trajectories");
  for (std::size_t r = 0; r < inputs.robots.size(); ++r) {
    write_tum_trajectory(out / "trajectories" / (inputs.robots[r].recording.id + ".txt"),
                         corrections[r].frames_corrected);
  }
  write_g2o(out / "pose_graph.g2o", back_end.pgo.graph);
  write_loop_closures(out / "loop_closures_inliers.txt", back_end.inlier_closures(inputs.closures));
}

}  // namespace mm::pipeline
