// `multimesh map DATASET_DIR -o OUT`: fuses each chosen robot's frames into a TSDF in its own pose
// frame and writes its marching-cubes mesh, plus OUT/stats.json. The fusion loop is the pipeline's
// (pipeline::fuse_robot), with one TSDF per robot and the stage libraries' defaults.

#include <spdlog/spdlog.h>
#include <sys/resource.h>
#include <tbb/global_control.h>

#include <filesystem>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "commands.h"
#include "config_args.h"
#include "dataset_args.h"
#include "multimesh/data/dataset.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/pipeline/robot_stages.h"

namespace mm::app {
namespace {

namespace fs = std::filesystem;

struct MapArgs {
  DatasetArgs data;
  std::string out;
  std::vector<std::string> robots;
  std::string poses = "groundtruth";
  std::string format = "ply";
  ConfigArgs config{{},
                    {},
                    false,
                    {{"--voxel", "fusion.voxel_size", {}},
                     {"--trunc", "fusion.truncation", {}},
                     {"--min-depth", "fusion.min_depth", {}},
                     {"--max-depth", "fusion.max_depth", {}},
                     {"--max-weight", "fusion.max_weight", {}},
                     {"--weighting", "fusion.weighting", {}},
                     {"--min-weight", "fusion.min_weight", {}},
                     {"--every", "fusion.every", {}},
                     {"--max-frames", "fusion.max_frames", {}},
                     {"--threads", "threads", {}}},
                    {{"--carve", "fusion.carve_free_space", "true",
                      "Also update voxels farther than the truncation in front of the surface"},
                     {"--no-color", "fusion.integrate_color", "false", "Do not fuse colour"}}};
};

/// `map`'s defaults: the stage libraries' own (TsdfOptions, MeshingOptions), one TSDF per robot.
pipeline::PipelineConfig map_defaults() {
  pipeline::PipelineConfig config;
  config.fusion = pipeline::FusionConfig{};
  config.fusion.submap_length = 0;
  return config;
}

/// Peak resident set size of this process, MB (Linux reports ru_maxrss in KiB).
double peak_rss_mb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return double(usage.ru_maxrss) / 1024.0;
}

const fs::path& trajectory_file(const RobotRecording& robot, const std::string& poses) {
  const std::optional<fs::path>& file = poses == "odometry" ? robot.odometry : robot.groundtruth;
  if (!file) {
    throw InputError(robot.sequence_dir, "robot " + robot.id + " has no " + poses +
                                             " trajectory in the manifest (choose --poses)");
  }
  return *file;
}

nlohmann::json stats_of(const pipeline::FusedMap& m) {
  const pipeline::FrameCounts& f = m.frames;
  return {{"frames_visited", f.visited},
          {"frames_integrated", f.fused},
          {"frames_skipped", f.skipped()},
          {"frames_without_pose", f.no_pose},
          {"frames_unreadable", f.unreadable},
          {"frames_non_finite_pose", f.non_finite_pose},
          {"frames_no_depth_in_range", f.no_depth_in_range},
          {"frames_without_color", f.without_color},
          {"read_seconds", m.read_wait_seconds},
          {"integrate_seconds", m.integrate_seconds},
          {"integrate_ms_per_frame", 1000.0 * m.integrate_seconds / double(f.fused)},
          {"mesh_seconds", m.mesh_seconds},
          {"vertices", m.mesh.num_vertices()},
          {"triangles", m.mesh.num_triangles()},
          {"active_voxels", m.active_voxels},
          {"blocks", m.blocks},
          {"tsdf_mb", double(m.memory_bytes) / (1024.0 * 1024.0)}};
}

/// Sums of the robots' figures (the mesh: all robots' triangles together).
pipeline::FusedMap total_of(const std::vector<pipeline::FusedMap>& maps) {
  pipeline::FusedMap total;
  for (const pipeline::FusedMap& m : maps) {
    pipeline::FrameCounts& t = total.frames;
    t.visited += m.frames.visited;
    t.fused += m.frames.fused;
    t.no_pose += m.frames.no_pose;
    t.unreadable += m.frames.unreadable;
    t.non_finite_pose += m.frames.non_finite_pose;
    t.no_depth_in_range += m.frames.no_depth_in_range;
    t.without_color += m.frames.without_color;
    total.read_wait_seconds += m.read_wait_seconds;
    total.integrate_seconds += m.integrate_seconds;
    total.mesh_seconds += m.mesh_seconds;
    total.active_voxels += m.active_voxels;
    total.blocks += m.blocks;
    total.memory_bytes += m.memory_bytes;
    append_mesh(total.mesh, m.mesh);
  }
  return total;
}

/// Each file atomically; if a later one fails, the meshes already written by this run go too.
void write_outputs(const fs::path& out, const std::vector<std::string>& ids,
                   const std::vector<pipeline::FusedMap>& maps, const std::string& format,
                   const nlohmann::json& stats) {
  std::vector<fs::path> written;
  try {
    for (std::size_t r = 0; r < maps.size(); ++r) {
      const fs::path dir = out / ids[r];
      std::error_code ec;
      fs::create_directories(dir, ec);
      if (ec) throw OutputError(dir, "cannot create the folder: " + ec.message());
      const fs::path file = dir / ("mesh." + format);
      write_mesh(file, maps[r].mesh);
      written.push_back(file);
    }
    write_text_file_atomically(out / "stats.json", stats.dump(2) + "\n");
  } catch (...) {
    for (const fs::path& file : written) {
      std::error_code ignored;
      fs::remove(file, ignored);
    }
    throw;
  }
}

void run_map(const MapArgs& args) {
  const pipeline::PipelineConfig config = build_config(args.config, map_defaults());
  if (args.config.list) {
    std::cout << pipeline::config_to_yaml(config);
    return;
  }
  std::unique_ptr<tbb::global_control> threads;
  if (config.threads > 0) {
    threads = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                    config.threads);
  }
  const DatasetManifest dataset = load_dataset(dataset_manifest_for(args.data, args.out));
  std::vector<const RobotRecording*> robots;
  for (const RobotRecording& r : dataset.robots) {
    if (args.robots.empty()) robots.push_back(&r);
  }
  for (const std::string& id : args.robots) robots.push_back(&dataset.robot(id));
  if (robots.empty()) throw InputError(dataset.manifest_path, "the dataset has no robots");

  // Every robot is fused and meshed before anything is written: a failed run writes no mesh.
  std::vector<pipeline::FusedMap> maps;
  std::vector<std::string> ids;
  for (const RobotRecording* robot : robots) {
    const Trajectory poses = read_tum_trajectory(trajectory_file(*robot, args.poses));
    maps.push_back(pipeline::fuse_robot(*robot, poses, config.fusion, "fusing robot " + robot->id));
    ids.push_back(robot->id);
  }
  const pipeline::FusedMap total = total_of(maps);
  nlohmann::json stats = {{"dataset", dataset.manifest_path.string()},
                          {"poses", args.poses},
                          {"config", pipeline::config_to_yaml(config)}};
  for (std::size_t r = 0; r < maps.size(); ++r) stats["robots"][ids[r]] = stats_of(maps[r]);
  const nlohmann::json totals = stats_of(total);
  for (const auto& item : totals.items()) stats[item.key()] = item.value();
  stats["peak_rss_mb"] = peak_rss_mb();
  write_outputs(args.out, ids, maps, args.format, stats);

  spdlog::info(
      "map: {} robot(s), {} frames fused ({} skipped): integrate {:.2f} s ({:.2f} ms/frame), "
      "mesh {:.3f} s, waiting for frames {:.2f} s; {} vertices, {} triangles, {} voxels; peak "
      "{:.0f} MB -> {}",
      maps.size(), total.frames.fused, total.frames.skipped(), total.integrate_seconds,
      1000.0 * total.integrate_seconds / double(total.frames.fused), total.mesh_seconds,
      total.read_wait_seconds, total.mesh.num_vertices(), total.mesh.num_triangles(),
      total.active_voxels, peak_rss_mb(), args.out);
}

}  // namespace

void add_map_command(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<MapArgs>();
  CLI::App* cmd = app.add_subcommand(
      "map", "Fuse each robot's depth (and colour) frames into a TSDF and write its mesh");
  add_dataset_options(*cmd, args->data);
  cmd->add_option("-o,--out", args->out, "Output folder: OUT/<robot id>/mesh.<format>, stats.json");
  cmd->add_option("--robot", args->robots, "Robot id to fuse (repeatable; default: all)");
  cmd->add_option("--poses", args->poses, "Trajectory to fuse at: groundtruth or odometry")
      ->check(CLI::IsMember({"groundtruth", "odometry"}))
      ->capture_default_str();
  cmd->add_option("--format", args->format, "Mesh format: ply or obj")
      ->check(CLI::IsMember({"ply", "obj"}))
      ->capture_default_str();
  add_config_options(*cmd, args->config);
  cmd->callback([args, &exit_code] {
    if (!args->config.list && (args->data.inputs.empty() || args->out.empty())) {
      throw InputError("map: DATASET_DIR and -o OUT are required");
    }
    run_map(*args);
    exit_code = 0;
  });
}

}  // namespace mm::app
