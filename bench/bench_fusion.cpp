// Fusion benchmark, our side: streams one robot's frames from a dataset, reading each frame in
// line (so that reading and fusing are timed apart and never overlap), times TSDF integration per
// frame, marching cubes, and the whole read + fuse + mesh; writes the mesh and a JSON report;
// optionally measures our mesh and another one (Open3D's, from bench/open3d_fusion.py) against a
// true surface, with the same sampling for both. scripts/bench_fusion.sh runs both sides on the
// same frames and prints the ratios.
//
// usage: bench_fusion DATASET_DIR OUT_DIR [--compare MESH.ply] [--truth MESH.ply] [--frames N]
//                     [--voxel M] [--trunc M] [--max-depth M] [--threads N] [--no-color]
//                     [--no-behind-bound] [--min-behind VOXELS] [--projective]
//                     [--no-grazing-weight] [--carve] [--split]
//
// --split (with --truth): the accuracy of each mesh also by the distance of its triangles to the
// nearest camera centre of the trajectory and by the cosine between their normal and the
// direction to that camera, to see at which range and incidence two fusions differ.

#include <sys/resource.h>
#include <tbb/global_control.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "multimesh/data/dataset.h"
#include "multimesh/data/error.h"
#include "multimesh/data/heap.h"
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

struct Arguments {
  std::filesystem::path dataset_dir, out_dir;
  std::string compare, truth;
  std::size_t max_frames = 0;
  int threads = 2;
  bool split = false;
  mm::tsdf::TsdfOptions tsdf;
};

const char* const kUsage =
    "usage: %s DATASET_DIR OUT_DIR [--compare MESH.ply] [--truth MESH.ply] [--frames N]"
    " [--voxel M] [--trunc M] [--max-depth M] [--threads N] [--no-color] [--no-behind-bound]"
    " [--min-behind VOXELS] [--projective] [--no-grazing-weight] [--carve] [--split]\n";

/// The settings of the Open3D side unless told otherwise: 2 cm voxels, 8 cm truncation, depth
/// (0, 4] m, colour; everything else at the library's defaults (those of `multimesh map`).
bool parse(int argc, char** argv, Arguments& a) {
  if (argc < 3) return false;
  a.dataset_dir = argv[1];
  a.out_dir = argv[2];
  a.tsdf.min_depth = 0.0;
  for (int i = 3; i < argc; ++i) {
    const std::string arg = argv[i];
    const bool has_value = i + 1 < argc;
    if (arg == "--compare" && has_value) {
      a.compare = argv[++i];
    } else if (arg == "--truth" && has_value) {
      a.truth = argv[++i];
    } else if (arg == "--frames" && has_value) {
      a.max_frames = std::stoul(argv[++i]);
    } else if (arg == "--voxel" && has_value) {
      a.tsdf.voxel_size = std::stod(argv[++i]);
    } else if (arg == "--trunc" && has_value) {
      a.tsdf.truncation = std::stod(argv[++i]);
    } else if (arg == "--max-depth" && has_value) {
      a.tsdf.max_depth = std::stod(argv[++i]);
    } else if (arg == "--threads" && has_value) {
      a.threads = std::stoi(argv[++i]);
    } else if (arg == "--no-color") {
      a.tsdf.integrate_color = false;
    } else if (arg == "--no-behind-bound") {
      a.tsdf.bound_behind_band = false;
    } else if (arg == "--min-behind" && has_value) {
      a.tsdf.min_behind_band_voxels = std::stod(argv[++i]);
    } else if (arg == "--projective") {
      a.tsdf.distance = mm::tsdf::Distance::kProjective;
    } else if (arg == "--no-grazing-weight") {
      a.tsdf.grazing_weight = false;
    } else if (arg == "--carve") {
      a.tsdf.carve_free_space = true;
    } else if (arg == "--split") {
      a.split = true;
    } else {
      std::fprintf(stderr, "unknown argument %s\n", argv[i]);
      return false;
    }
  }
  return true;
}

struct FusionTimes {
  std::vector<double> integrate_ms;  ///< per frame
  double integrate_cpu_seconds = 0;
  double read_seconds = 0;
  double mesh_seconds = 0, mesh_cpu_seconds = 0;
  double end_to_end_seconds = 0;  ///< from the first read to the mesh
  double end_to_end_cpu_seconds = 0;
  std::size_t blocks_touched = 0;
  std::vector<Eigen::Vector3d> camera_centres;  ///< world frame, one per frame
};

mm::TriangleMesh fuse_and_mesh(mm::SequenceReader& reader, const mm::PinholeCamera& camera,
                               mm::tsdf::TsdfVolume& volume, FusionTimes& times) {
  const mm::Stopwatch watch;
  const double cpu_at_start = process_cpu_seconds();
  mm::Frame frame;
  for (;;) {
    const mm::Stopwatch read_watch;
    if (!reader.next(frame)) break;
    times.read_seconds += read_watch.seconds();
    const mm::ColorImage* rgb =
        frame.color && frame.color->width == frame.depth.width ? &*frame.color : nullptr;
    const mm::Stopwatch integrate_watch;
    const double cpu_start = process_cpu_seconds();
    times.blocks_touched +=
        volume.integrate(frame.depth, rgb, camera, frame.T_world_camera).blocks_touched;
    times.integrate_cpu_seconds += process_cpu_seconds() - cpu_start;
    times.integrate_ms.push_back(1000.0 * integrate_watch.seconds());
    times.camera_centres.push_back(frame.T_world_camera.translation());
  }
  const mm::Stopwatch mesh_watch;
  const double mesh_cpu_start = process_cpu_seconds();
  mm::TriangleMesh mesh = mm::meshing::extract_mesh(volume);
  times.mesh_seconds = mesh_watch.seconds();
  times.mesh_cpu_seconds = process_cpu_seconds() - mesh_cpu_start;
  times.end_to_end_seconds = watch.seconds();
  times.end_to_end_cpu_seconds = process_cpu_seconds() - cpu_at_start;
  return mesh;
}

nlohmann::json timing_report(const FusionTimes& t) {
  std::vector<double> sorted = t.integrate_ms;
  std::sort(sorted.begin(), sorted.end());
  double total = 0;
  for (double ms : sorted) total += ms;
  const double frames = double(sorted.size());
  return {{"frames", sorted.size()},
          {"integrate_ms_per_frame", total / frames},
          {"integrate_ms_median", sorted[sorted.size() / 2]},
          {"integrate_ms_p90", sorted[sorted.size() * 9 / 10]},
          {"integrate_cpu_ms_per_frame", 1000.0 * t.integrate_cpu_seconds / frames},
          {"read_ms_per_frame", 1000.0 * t.read_seconds / frames},
          {"mesh_seconds", t.mesh_seconds},
          {"mesh_cpu_seconds", t.mesh_cpu_seconds},
          {"end_to_end_seconds", t.end_to_end_seconds},
          {"end_to_end_cpu_seconds", t.end_to_end_cpu_seconds},
          {"blocks_per_frame", double(t.blocks_touched) / frames}};
}

/// Accuracy (mean distance of a mesh to the true surface) and completeness (share of the true
/// surface within 2.5 voxels of the mesh), the same sampling for every mesh measured.
void add_truth_figures(nlohmann::json& report, const std::string& prefix,
                       const mm::TriangleMesh& mesh, const mm::TriangleMesh& truth,
                       double voxel_size) {
  mm::meshing::SurfaceSampling sampling;
  sampling.spacing = std::min(0.005, voxel_size / 4);
  const auto accuracy = mm::meshing::surface_distance(mesh, truth, sampling);
  report[prefix + "accuracy_mean_mm"] = 1000.0 * accuracy.mean;
  report[prefix + "accuracy_median_mm"] = 1000.0 * accuracy.median;
  report[prefix + "completeness"] =
      mm::meshing::completeness(truth, mesh, 2.5 * voxel_size, sampling);
}

/// Where each triangle was seen from: the distance from its centroid to the nearest camera centre
/// (every tenth frame's) and the |cosine| between its normal and the direction to that camera.
struct TriangleViews {
  std::vector<double> distance, cosine;
};

TriangleViews triangle_views(const mm::TriangleMesh& mesh,
                             const std::vector<Eigen::Vector3d>& centres) {
  std::vector<Eigen::Vector3d> kept;
  for (std::size_t i = 0; i < centres.size(); i += 10) kept.push_back(centres[i]);
  TriangleViews views;
  views.distance.resize(mesh.num_triangles());
  views.cosine.resize(mesh.num_triangles());
  for (std::size_t t = 0; t < mesh.num_triangles(); ++t) {
    const Eigen::Vector3i& tri = mesh.triangles[t];
    const Eigen::Vector3d a = mesh.vertices[tri[0]].cast<double>();
    const Eigen::Vector3d b = mesh.vertices[tri[1]].cast<double>();
    const Eigen::Vector3d c = mesh.vertices[tri[2]].cast<double>();
    const Eigen::Vector3d centroid = (a + b + c) / 3;
    double best = std::numeric_limits<double>::infinity();
    Eigen::Vector3d nearest = Eigen::Vector3d::Zero();
    for (const Eigen::Vector3d& centre : kept) {
      const double d2 = (centroid - centre).squaredNorm();
      if (d2 < best) {
        best = d2;
        nearest = centre;
      }
    }
    const Eigen::Vector3d normal = (b - a).cross(c - a).normalized();
    views.distance[t] = std::sqrt(best);
    views.cosine[t] = std::abs(normal.dot((nearest - centroid).normalized()));
  }
  return views;
}

/// The triangles of `mesh` whose key lies in [lo, hi), on the whole vertex array (only the
/// triangles are sampled).
mm::TriangleMesh triangles_in(const mm::TriangleMesh& mesh, const std::vector<double>& key,
                              double lo, double hi) {
  mm::TriangleMesh part;
  part.vertices = mesh.vertices;
  for (std::size_t t = 0; t < mesh.num_triangles(); ++t) {
    if (key[t] >= lo && key[t] < hi) part.triangles.push_back(mesh.triangles[t]);
  }
  return part;
}

/// Per bin of camera distance and of incidence: each mesh's share of its own area there (through
/// its samples) and its mean distance to the true surface.
nlohmann::json split_accuracy(const std::vector<const mm::TriangleMesh*>& meshes,
                              const mm::TriangleMesh& truth,
                              const std::vector<Eigen::Vector3d>& centres, double voxel_size) {
  mm::meshing::SurfaceSampling sampling;
  sampling.spacing = std::min(0.005, voxel_size / 4);
  const std::vector<std::pair<double, double>> distances = {
      {0, 1}, {1, 2}, {2, 3}, {3, 4}, {4, 1e9}};
  const std::vector<std::pair<double, double>> cosines = {
      {0, 0.5}, {0.5, 0.7}, {0.7, 0.85}, {0.85, 0.95}, {0.95, 1.01}};
  nlohmann::json out;
  for (std::size_t m = 0; m < meshes.size(); ++m) {
    const TriangleViews views = triangle_views(*meshes[m], centres);
    const double all = double(mm::meshing::sample_surface(*meshes[m], sampling).size());
    auto bins = [&](const char* name, const std::vector<double>& key, const auto& edges) {
      for (std::size_t b = 0; b < edges.size(); ++b) {
        const auto part = triangles_in(*meshes[m], key, edges[b].first, edges[b].second);
        const auto d = mm::meshing::surface_distance(part, truth, sampling);
        auto& bin = out[name][b];
        bin["from"] = edges[b].first;
        bin["to"] = std::min(edges[b].second, 1e3);
        bin[m == 0 ? "area_share" : "other_area_share"] = double(d.samples) / all;
        bin[m == 0 ? "accuracy_mean_mm" : "other_accuracy_mean_mm"] = 1000.0 * d.mean;
      }
    };
    bins("by_camera_distance_m", views.distance, distances);
    bins("by_incidence_cosine", views.cosine, cosines);
  }
  return out;
}

int run(int argc, char** argv) {
  Arguments args;
  if (!parse(argc, argv, args)) {
    std::fprintf(stderr, kUsage, argv[0]);
    return 2;
  }
  // Pinned, as Open3D's side is (OMP_NUM_THREADS): the ratio compares equal thread counts.
  tbb::global_control threads(tbb::global_control::max_allowed_parallelism,
                              std::size_t(std::max(1, args.threads)));
  const mm::DatasetManifest dataset = mm::load_dataset(args.dataset_dir);
  const mm::RobotRecording& robot = dataset.robots.front();
  if (!robot.groundtruth) throw mm::InputError(dataset.manifest_path, "robot has no groundtruth");
  mm::SequenceReader::Options read_options;
  read_options.load_color = args.tsdf.integrate_color;
  read_options.max_frames = args.max_frames;
  mm::SequenceReader reader(robot, mm::read_tum_trajectory(*robot.groundtruth), read_options);
  const double baseline_rss = peak_rss_mb();

  mm::tsdf::TsdfVolume volume(args.tsdf);
  FusionTimes times;
  const mm::TriangleMesh mesh = fuse_and_mesh(reader, robot.camera, volume, times);
  if (times.integrate_ms.empty()) throw mm::InputError(dataset.manifest_path, "no frame was used");
  nlohmann::json report = timing_report(times);
  report["threads"] = args.threads;
  report["bound_behind_band"] = args.tsdf.bound_behind_band;
  report["peak_rss_mb"] = peak_rss_mb();
  report["baseline_rss_mb"] = baseline_rss;
  report["rss_process"] = "bench_fusion (C++): one frame, the TSDF and the mesh";
  report["tsdf_mb"] = double(volume.memory_bytes()) / (1024.0 * 1024.0);
  report["active_voxels"] = volume.active_voxels();
  report["grid_hash"] = std::to_string(volume.content_hash());
  report["vertices"] = mesh.num_vertices();
  report["triangles"] = mesh.num_triangles();
  std::filesystem::create_directories(args.out_dir);
  mm::write_mesh(args.out_dir / "ours.ply", mesh);
  const mm::TriangleMesh truth =
      args.truth.empty() ? mm::TriangleMesh{} : mm::read_mesh(args.truth);
  if (!args.truth.empty()) add_truth_figures(report, "", mesh, truth, args.tsdf.voxel_size);
  if (!args.compare.empty()) {
    const mm::TriangleMesh other = mm::read_mesh(args.compare);
    report["symmetric_mean_distance"] = mm::meshing::symmetric_mean_distance(mesh, other);
    if (!args.truth.empty())
      add_truth_figures(report, "other_", other, truth, args.tsdf.voxel_size);
    if (args.split && !args.truth.empty()) {
      report["split"] =
          split_accuracy({&mesh, &other}, truth, times.camera_centres, args.tsdf.voxel_size);
    }
  } else if (args.split && !args.truth.empty()) {
    report["split"] = split_accuracy({&mesh}, truth, times.camera_centres, args.tsdf.voxel_size);
  }
  mm::write_text_file_atomically(args.out_dir / "ours.json", report.dump(2) + "\n");
  std::printf("%s\n", report.dump(2).c_str());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  mm::keep_freed_heap_for_reuse();  // as multimesh does: its reads are what `map` pays
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_fusion: %s\n", e.what());
    return 1;
  }
}
