// Fusion benchmark, our side: streams one robot's frames from a dataset, times TSDF integration per
// frame and marching cubes, writes the mesh and a JSON report; optionally measures the symmetric
// mean surface distance to another mesh (Open3D's, from bench/open3d_fusion.py).
// scripts/bench_fusion.sh runs both sides on the same frames and prints the ratios.
//
// usage: bench_fusion DATASET_DIR OUT_DIR [--compare MESH.ply] [--frames N] [--no-color]
//                     [--no-behind-bound] [--min-behind VOXELS]

#include <sys/resource.h>
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "multimesh/data/dataset.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/sequence.h"
#include "multimesh/data/stopwatch.h"
#include "multimesh/meshing/marching_cubes.h"
#include "multimesh/meshing/surface_distance.h"
#include "multimesh/tsdf/tsdf_volume.h"

namespace {

double peak_rss_mb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return double(usage.ru_maxrss) / 1024.0;
}

/// CPU time of the whole process (all threads), seconds: on a loaded machine the wall clock
/// measures the other jobs too, so both are reported.
double process_cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

int run(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr,
                 "usage: %s DATASET_DIR OUT_DIR [--compare MESH.ply] [--frames N] [--no-color]"
                 " [--no-behind-bound] [--min-behind VOXELS]\n",
                 argv[0]);
    return 2;
  }
  const std::filesystem::path dataset_dir = argv[1], out_dir = argv[2];
  std::string compare;
  std::size_t max_frames = 0;
  bool color = true;
  mm::tsdf::TsdfOptions options;
  for (int i = 3; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--compare") && i + 1 < argc) {
      compare = argv[++i];
    } else if (!std::strcmp(argv[i], "--frames") && i + 1 < argc) {
      max_frames = std::stoul(argv[++i]);
    } else if (!std::strcmp(argv[i], "--no-color")) {
      color = false;
    } else if (!std::strcmp(argv[i], "--no-behind-bound")) {
      options.bound_behind_band = false;
    } else if (!std::strcmp(argv[i], "--min-behind") && i + 1 < argc) {
      options.min_behind_band_voxels = std::stod(argv[++i]);
    } else {
      std::fprintf(stderr, "unknown argument %s\n", argv[i]);
      return 2;
    }
  }
  const mm::DatasetManifest dataset = mm::load_dataset(dataset_dir);
  const mm::RobotRecording& robot = dataset.robots.front();
  if (!robot.groundtruth) throw mm::InputError(dataset.manifest_path, "robot has no groundtruth");
  mm::SequenceReader::Options read_options;
  read_options.load_color = color;
  read_options.max_frames = max_frames;
  mm::SequenceReader reader(robot, mm::read_tum_trajectory(*robot.groundtruth), read_options);

  // The settings of the Open3D side: 2 cm voxels, 8 cm truncation, depth (0, 4] m, colour.
  options.voxel_size = 0.02;
  options.truncation = 0.08;
  options.max_depth = 4.0;
  options.min_depth = 0.0;
  options.integrate_color = color;
  mm::tsdf::TsdfVolume volume(options);

  std::vector<double> frame_ms;
  double integrate_cpu = 0;
  std::size_t blocks_touched = 0;
  mm::Frame frame;
  while (reader.next(frame)) {
    const mm::ColorImage* rgb =
        frame.color && frame.color->width == frame.depth.width ? &*frame.color : nullptr;
    const mm::Stopwatch stopwatch;
    const double cpu_start = process_cpu_seconds();
    blocks_touched +=
        volume.integrate(frame.depth, rgb, robot.camera, frame.T_world_camera).blocks_touched;
    integrate_cpu += process_cpu_seconds() - cpu_start;
    frame_ms.push_back(1000.0 * stopwatch.seconds());
  }
  if (frame_ms.empty()) throw mm::InputError(dataset.manifest_path, "no frame could be used");
  const mm::Stopwatch mesh_stopwatch;
  const double mesh_cpu_start = process_cpu_seconds();
  const mm::TriangleMesh mesh = mm::meshing::extract_mesh(volume);
  const double mesh_seconds = mesh_stopwatch.seconds();
  const double mesh_cpu = process_cpu_seconds() - mesh_cpu_start;
  const double peak = peak_rss_mb();

  std::vector<double> sorted = frame_ms;
  std::sort(sorted.begin(), sorted.end());
  double total = 0;
  for (double ms : frame_ms) total += ms;
  nlohmann::json report = {
      {"frames", frame_ms.size()},
      {"integrate_ms_per_frame", total / double(frame_ms.size())},
      {"integrate_ms_median", sorted[sorted.size() / 2]},
      {"integrate_ms_p90", sorted[sorted.size() * 9 / 10]},
      {"integrate_cpu_ms_per_frame", 1000.0 * integrate_cpu / double(frame_ms.size())},
      {"mesh_seconds", mesh_seconds},
      {"mesh_cpu_seconds", mesh_cpu},
      {"peak_rss_mb", peak},
      {"tsdf_mb", double(volume.memory_bytes()) / (1024.0 * 1024.0)},
      {"active_voxels", volume.active_voxels()},
      {"blocks_per_frame", double(blocks_touched) / double(frame_ms.size())},
      {"vertices", mesh.num_vertices()},
      {"triangles", mesh.num_triangles()}};
  std::filesystem::create_directories(out_dir);
  mm::write_mesh(out_dir / "ours.ply", mesh);
  if (!compare.empty()) {
    const mm::TriangleMesh other = mm::read_mesh(compare);
    mm::meshing::SurfaceSampling sampling;
    sampling.spacing = 0.005;
    const auto there = mm::meshing::surface_distance(mesh, other, sampling);
    const auto back = mm::meshing::surface_distance(other, mesh, sampling);
    report["distance_to_other_mean"] = there.mean;
    report["distance_from_other_mean"] = back.mean;
    report["symmetric_mean_distance"] = 0.5 * (there.mean + back.mean);
    report["distance_to_other_median"] = there.median;
    report["distance_from_other_median"] = back.median;
  }
  mm::write_text_file_atomically(out_dir / "ours.json", report.dump(2) + "\n");
  std::printf("%s\n", report.dump(2).c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_fusion: %s\n", e.what());
    return 1;
  }
}
