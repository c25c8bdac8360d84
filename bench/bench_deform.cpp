// Deformation beside re-integration, in one run on the same data: robot "a" of the synthetic
// default dataset (generated at bench time, `multimesh synth` defaults), fused in its drifting
// odometry frame with `multimesh run`'s built-in settings (1 cm voxels, 2 m sub-maps). Its ground
// truth stands in for the optimised trajectory (the best a back end can give), and both sides
// move the map onto it:
//  - deformation: graph build + optimise (seed eq. 11) + deform (eq. 12-13) of the odometry mesh,
//    one graph per sub-map, as `multimesh run` does (pipeline::deform_robot);
//  - re-integration: every fused frame again at the same poses into one TSDF + marching cubes
//    (pipeline::fuse_robot, as `multimesh run --reintegrate`).
// Prints both times and deformation / re-integration, and each map's accuracy and completeness
// against the dataset's true mesh, so that a fast deformation that moved nothing would show.
//
//   bench_deform [--threads N] [--keep DIR]
// Default 2 threads, the dataset in a temporary folder; --keep DIR generates it in DIR and keeps
// it, and a later run with the same DIR reuses it.

#include <tbb/global_control.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "machine_load.h"
#include "multimesh/data/dataset.h"
#include "multimesh/data/io.h"
#include "multimesh/data/progress.h"
#include "multimesh/data/stopwatch.h"
#include "multimesh/pipeline/config.h"
#include "multimesh/pipeline/evaluation.h"
#include "multimesh/pipeline/robot_stages.h"
#include "multimesh/synth/synthetic_dataset.h"
#include "value_flags.h"

namespace {

namespace fs = std::filesystem;

struct Options {
  int threads = 2;
  fs::path keep;  ///< empty: a temporary folder, removed at the end
};

Options parse(int argc, char** argv) {
  const auto flags = mm::bench::parse_value_flags(argc, argv, {"--threads", "--keep"},
                                                  "bench_deform [--threads N] [--keep DIR]");
  Options o;
  o.threads = int(mm::bench::flag_or(flags, "--threads", o.threads));
  if (flags.count("--keep") != 0) o.keep = flags.at("--keep");
  return o;
}

/// Keyframes chosen on the odometry as `multimesh run` chooses them, each with its true pose as
/// the optimised one.
std::vector<mm::deform::Keyframe> keyframes_onto_truth(const mm::pipeline::FusedMap& fused,
                                                       const mm::Trajectory& odometry,
                                                       const mm::Trajectory& truth,
                                                       const mm::pipeline::PipelineConfig& config) {
  std::vector<mm::deform::Keyframe> keyframes;
  for (double stamp :
       mm::pipeline::choose_keyframes(odometry, fused.fused_stamps, config.keyframes)) {
    const auto odom = odometry.at(stamp), world = truth.at(stamp);
    if (odom && world) keyframes.push_back({stamp, *odom, *world});
  }
  return keyframes;
}

void compare(const mm::DatasetManifest& manifest, int threads) {
  const mm::RobotRecording& robot = manifest.robots.front();
  mm::pipeline::PipelineConfig config;
  config.deformation.num_threads = threads;
  mm::pipeline::FusionConfig one_map = config.fusion;
  one_map.submap_length = 0;  // re-fusion has no drift to keep apart (pipeline.cpp does the same)
  const mm::Trajectory odometry = mm::read_tum_trajectory(*robot.odometry);
  const mm::Trajectory truth = mm::read_tum_trajectory(*robot.groundtruth);

  const mm::pipeline::FusedMap fused =
      mm::pipeline::fuse_robot(robot, odometry, config.fusion, "odometry");
  const std::vector<mm::deform::Keyframe> keyframes =
      keyframes_onto_truth(fused, odometry, truth, config);
  if (keyframes.empty()) {
    std::fprintf(stderr, "bench_deform: no fused frame of robot %s has both poses\n",
                 robot.id.c_str());
    std::exit(1);
  }
  std::printf(
      "robot %s: %zu frames, %zu sub-maps, %zu keyframes, odometry mesh %zu vertices (fused in "
      "%.2f s + meshed in %.2f s: the input, not timed below)\n",
      robot.id.c_str(), fused.fused_stamps.size(), fused.submaps.size(), keyframes.size(),
      fused.mesh.num_vertices(), fused.integrate_seconds, fused.mesh_seconds);
  std::fflush(stdout);

  mm::bench::print_load_before("deformation");
  const mm::pipeline::DeformedMap deformed =
      mm::pipeline::deform_robot(fused, keyframes, robot.camera, config.deformation);
  mm::bench::print_load_before("re-integration");
  const mm::pipeline::FusedMap refused =
      mm::pipeline::fuse_robot(robot, truth, one_map, "re-integration");
  // Re-integration reads every frame again; the wait for frames the prefetcher did not hide counts.
  const double reintegration =
      refused.read_wait_seconds + refused.integrate_seconds + refused.mesh_seconds;

  // The figures `multimesh run` reports: accuracy against the true mesh, and completeness of
  // the true mesh (the whole room, of which one robot sees a part) within 5 cm.
  const mm::TriangleMesh true_mesh = mm::read_mesh(*manifest.ground_truth_mesh);
  const mm::pipeline::ReferenceSurface truth_surface(true_mesh, config.evaluation.sample_spacing);
  const double threshold = config.evaluation.completeness_threshold;
  const auto row = [&](const char* side, double seconds, const mm::TriangleMesh& map,
                       const std::string& detail) {
    const mm::pipeline::MeshFigures f = truth_surface.figures(map, threshold);
    char time[32] = "-";
    if (seconds >= 0) std::snprintf(time, sizeof time, "%.2f", seconds);
    std::printf("  %-40s %9s %10zu %12.2f %13.3f   %s\n", side, time, map.num_vertices(),
                1000 * f.accuracy_mean_m, f.completeness, detail.c_str());
    std::fflush(stdout);
  };
  char detail[160];
  std::printf("  %-40s %9s %10s %12s %13s\n", "side", "seconds", "vertices", "accuracy mm",
              "completeness");
  // The input as the pipeline's "before" figures place it: the odometry frame put on the true
  // trajectory at the first keyframe (the first fused frame).
  const mm::Pose T_world_odom =
      keyframes.front().T_world_camera_optimised * keyframes.front().T_odom_camera.inverse();
  row("odometry mesh (at the first true pose)", -1,
      mm::pipeline::transformed(fused.mesh, T_world_odom), "");
  std::snprintf(detail, sizeof detail, "build %.2f + optimise %.2f s, %zu nodes",
                deformed.stats.build_seconds, deformed.stats.optimize_seconds,
                deformed.stats.num_nodes);
  row("deformation (build + optimise + deform)", deformed.seconds, deformed.mesh, detail);
  std::snprintf(detail, sizeof detail, "integrate %.2f + marching cubes %.2f s",
                refused.integrate_seconds, refused.mesh_seconds);
  row("re-integration (TSDF + marching cubes)", reintegration, refused.mesh, detail);
  std::printf("  deformation / re-integration time: %.3f (frames re-fused: %zu of %zu)\n",
              deformed.seconds / reintegration, refused.fused_stamps.size(),
              fused.fused_stamps.size());
}

}  // namespace

int main(int argc, char** argv) {
  const Options options = parse(argc, argv);
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism,
                            std::size_t(options.threads));
  mm::Progress::set_enabled(false);
  const fs::path dir = options.keep.empty() ? fs::temp_directory_path() /
                                                  ("bench_deform_" + std::to_string(getpid()))
                                            : options.keep;
  std::printf("== Deformation beside re-integration: TBB threads %d on both sides ==\n",
              options.threads);
  if (!options.keep.empty() && fs::exists(dir / "dataset.yaml")) {
    std::printf("synthetic dataset reused from %s (made by an earlier --keep run)\n", dir.c_str());
  } else {
    const mm::Stopwatch clock;
    mm::synth::generate_synthetic_dataset(dir, mm::synth::SynthOptions{});
    std::printf("synthetic default dataset generated in %.1f s (%s)\n", clock.seconds(),
                dir.c_str());
  }
  compare(mm::load_dataset(dir), options.threads);
  mm::bench::print_idle_verdict();
  if (options.keep.empty()) fs::remove_all(dir);
  return 0;
}
