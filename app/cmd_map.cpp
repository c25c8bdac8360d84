// `multimesh map DATASET_DIR -o OUT`: fuses each chosen robot's frames into a TSDF in its own pose
// frame and writes its marching-cubes mesh, plus OUT/stats.json.

#include <spdlog/spdlog.h>
#include <sys/resource.h>

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <exception>
#include <filesystem>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "commands.h"
#include "multimesh/data/dataset.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/progress.h"
#include "multimesh/data/sequence.h"
#include "multimesh/meshing/marching_cubes.h"
#include "multimesh/tsdf/tsdf_volume.h"

namespace mm::app {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

struct MapOptions {
  std::string dataset;
  std::string out;
  std::vector<std::string> robots;
  std::string poses = "groundtruth";
  std::string format = "ply";
  std::string weighting = "constant";
  tsdf::TsdfOptions tsdf;
  meshing::MeshingOptions meshing;
  std::size_t every = 1;
  std::size_t max_frames = 0;
};

struct RobotResult {
  std::string id;
  TriangleMesh mesh;
  std::size_t frames_integrated = 0;
  std::size_t frames_skipped = 0;
  double read_seconds = 0;
  double integrate_seconds = 0;
  double mesh_seconds = 0;
  std::size_t active_voxels = 0;
  std::size_t blocks = 0;
  std::size_t tsdf_bytes = 0;
};

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

/// Peak resident set size of this process, MB (Linux reports ru_maxrss in KiB).
double peak_rss_mb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return double(usage.ru_maxrss) / 1024.0;
}

bool finite_pose(const Pose& pose) { return pose.matrix().allFinite(); }

/// Reads the frames on a thread of its own, up to two ahead, so that decoding the next frame's
/// images overlaps the fusion of this one. Frames, errors and skip counts arrive in the reader's
/// order: the map is the same as with reading in line.
class FramePrefetcher {
 public:
  struct Item {
    bool have = false;  ///< false at the end (or with `error`)
    Frame frame;
    std::exception_ptr error;       ///< what reading this frame threw
    std::size_t newly_skipped = 0;  ///< frames the reader skipped (no pose) before this one
  };

  explicit FramePrefetcher(SequenceReader& reader) : reader_(reader), thread_([this] { run(); }) {}
  ~FramePrefetcher() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    changed_.notify_all();
    thread_.join();
  }
  FramePrefetcher(const FramePrefetcher&) = delete;
  FramePrefetcher& operator=(const FramePrefetcher&) = delete;

  /// The next item; blocks until the reader thread has it.
  Item next() {
    std::unique_lock<std::mutex> lock(mutex_);
    changed_.wait(lock, [&] { return !queue_.empty(); });
    Item item = std::move(queue_.front());
    queue_.pop_front();
    changed_.notify_all();
    return item;
  }

 private:
  static constexpr std::size_t kAhead = 2;

  void run() {
    for (;;) {
      Item item;
      const std::size_t skipped_before = reader_.frames_skipped();
      try {
        item.have = reader_.next(item.frame);
      } catch (...) {
        item.error = std::current_exception();
      }
      item.newly_skipped = reader_.frames_skipped() - skipped_before;
      const bool last = !item.have && !item.error;
      std::unique_lock<std::mutex> lock(mutex_);
      changed_.wait(lock, [&] { return stop_ || queue_.size() < kAhead; });
      if (stop_) return;
      queue_.push_back(std::move(item));
      changed_.notify_all();
      if (last) return;
    }
  }

  SequenceReader& reader_;
  std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<Item> queue_;
  bool stop_ = false;
  std::thread thread_;  // last: started once the members it uses exist
};

RobotResult map_robot(const RobotRecording& robot, const MapOptions& options) {
  const bool odometry = options.poses == "odometry";
  const std::optional<fs::path>& trajectory_file = odometry ? robot.odometry : robot.groundtruth;
  if (!trajectory_file) {
    throw InputError(robot.sequence_dir, "robot " + robot.id + " has no " + options.poses +
                                             " trajectory in the manifest (choose --poses)");
  }
  SequenceReader::Options read_options;
  read_options.load_color = options.tsdf.integrate_color;
  read_options.every = options.every;
  read_options.max_frames = options.max_frames;
  SequenceReader reader(robot, read_tum_trajectory(*trajectory_file), read_options);

  RobotResult result;
  result.id = robot.id;
  tsdf::TsdfVolume volume(options.tsdf);
  std::size_t unusable = 0;  // frames the reader delivered that we could not use
  {
    Progress progress("fusing robot " + robot.id, reader.frames_to_visit());
    FramePrefetcher prefetcher(reader);
    for (;;) {
      // read_seconds: time spent waiting for the reader thread (decoding not overlapped).
      const auto read_start = Clock::now();
      FramePrefetcher::Item item = prefetcher.next();
      result.read_seconds += seconds_since(read_start);
      progress.advance(item.newly_skipped);
      if (item.error) {
        try {
          std::rethrow_exception(item.error);
        } catch (const InputError& e) {
          // An unreadable or malformed image: skip that frame, say why, go on with the next.
          spdlog::warn("skipped: {}", e.what());
          ++unusable;
          progress.advance();
          continue;
        }
      }
      if (!item.have) break;
      const Frame& frame = item.frame;
      if (!finite_pose(frame.T_world_camera)) {
        spdlog::warn("{}: frame {} ({}): pose is not finite, skipped", robot.sequence_dir.string(),
                     frame.index, frame.depth_path);
        ++unusable;
        progress.advance();
        continue;
      }
      const ColorImage* color = frame.color && frame.color->width == frame.depth.width &&
                                        frame.color->height == frame.depth.height
                                    ? &*frame.color
                                    : nullptr;
      const auto start = Clock::now();
      const tsdf::IntegrationStats stats =
          volume.integrate(frame.depth, color, robot.camera, frame.T_world_camera);
      result.integrate_seconds += seconds_since(start);
      if (stats.valid_pixels == 0) {
        spdlog::debug("{}: frame {} ({}): no depth within [{}, {}] m, skipped",
                      robot.sequence_dir.string(), frame.index, frame.depth_path,
                      options.tsdf.min_depth, options.tsdf.max_depth);
        ++unusable;
      } else {
        ++result.frames_integrated;
      }
      progress.advance();
    }
  }
  result.frames_skipped = reader.frames_skipped() + unusable;
  if (result.frames_integrated == 0) {
    throw InputError(robot.sequence_dir / "depth.txt",
                     "robot " + robot.id + ": no frame could be used (" +
                         std::to_string(result.frames_skipped) +
                         " skipped: no pose, unreadable image or no depth in range)");
  }
  if (reader.frames_skipped() > 0) {
    spdlog::info("robot {}: {} frames had no pose, e.g. {}", robot.id, reader.frames_skipped(),
                 reader.skip_reasons().front());
  }
  const auto mesh_start = Clock::now();
  result.mesh = meshing::extract_mesh(volume, options.meshing);
  result.mesh_seconds = seconds_since(mesh_start);
  result.active_voxels = volume.active_voxels();
  result.blocks = volume.blocks();
  result.tsdf_bytes = volume.memory_bytes();
  return result;
}

nlohmann::json stats_of(const RobotResult& r) {
  return {{"frames_integrated", r.frames_integrated},
          {"frames_skipped", r.frames_skipped},
          {"read_seconds", r.read_seconds},
          {"integrate_seconds", r.integrate_seconds},
          {"integrate_ms_per_frame", 1000.0 * r.integrate_seconds / double(r.frames_integrated)},
          {"mesh_seconds", r.mesh_seconds},
          {"vertices", r.mesh.num_vertices()},
          {"triangles", r.mesh.num_triangles()},
          {"active_voxels", r.active_voxels},
          {"blocks", r.blocks},
          {"tsdf_mb", double(r.tsdf_bytes) / (1024.0 * 1024.0)}};
}

void run_map(const MapOptions& options) {
  if (options.poses != "groundtruth" && options.poses != "odometry") {
    throw InputError("--poses must be groundtruth or odometry, not " + options.poses);
  }
  if (options.format != "ply" && options.format != "obj") {
    throw InputError("--format must be ply or obj, not " + options.format);
  }
  const DatasetManifest dataset = load_dataset(options.dataset);
  std::vector<const RobotRecording*> robots;
  if (options.robots.empty()) {
    for (const RobotRecording& r : dataset.robots) robots.push_back(&r);
  } else {
    for (const std::string& id : options.robots) robots.push_back(&dataset.robot(id));
  }
  if (robots.empty()) throw InputError(dataset.manifest_path, "the dataset has no robots");

  // Every robot is fused and meshed before anything is written: a failed run writes no mesh.
  std::vector<RobotResult> results;
  for (const RobotRecording* robot : robots) results.push_back(map_robot(*robot, options));

  const fs::path out(options.out);
  nlohmann::json stats;
  stats["dataset"] = dataset.manifest_path.string();
  stats["poses"] = options.poses;
  stats["voxel_size"] = options.tsdf.voxel_size;
  stats["truncation"] = options.tsdf.truncation;
  stats["max_depth"] = options.tsdf.max_depth;
  stats["min_weight"] = options.meshing.min_weight;
  stats["weighting"] = options.weighting;
  RobotResult total;
  for (const RobotResult& r : results) {
    stats["robots"][r.id] = stats_of(r);
    total.frames_integrated += r.frames_integrated;
    total.frames_skipped += r.frames_skipped;
    total.read_seconds += r.read_seconds;
    total.integrate_seconds += r.integrate_seconds;
    total.mesh_seconds += r.mesh_seconds;
    total.active_voxels += r.active_voxels;
    total.blocks += r.blocks;
    total.tsdf_bytes += r.tsdf_bytes;
    append_mesh(total.mesh, r.mesh);
  }
  const nlohmann::json totals = stats_of(total);
  for (const auto& item : totals.items()) stats[item.key()] = item.value();
  stats["peak_rss_mb"] = peak_rss_mb();

  // Each file is written atomically; if a later one fails, the meshes of this run are removed too.
  std::vector<fs::path> written;
  try {
    for (const RobotResult& r : results) {
      const fs::path dir = out / r.id;
      std::error_code ec;
      fs::create_directories(dir, ec);
      if (ec) throw OutputError(dir, "cannot create the folder: " + ec.message());
      const fs::path file = dir / ("mesh." + options.format);
      write_mesh(file, r.mesh);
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

  spdlog::info(
      "map: {} robot(s), {} frames fused ({} skipped): integrate {:.2f} s ({:.2f} ms/frame), "
      "mesh {:.3f} s, read {:.2f} s; {} vertices, {} triangles, {} voxels; peak {:.0f} MB -> {}",
      results.size(), total.frames_integrated, total.frames_skipped, total.integrate_seconds,
      1000.0 * total.integrate_seconds / double(total.frames_integrated), total.mesh_seconds,
      total.read_seconds, total.mesh.num_vertices(), total.mesh.num_triangles(),
      total.active_voxels, peak_rss_mb(), out.string());
}

}  // namespace

void add_map_command(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<MapOptions>();
  CLI::App* cmd = app.add_subcommand(
      "map", "Fuse each robot's depth (and colour) frames into a TSDF and write its mesh");
  cmd->add_option("DATASET_DIR", options->dataset, "Dataset folder or its dataset.yaml")
      ->required();
  cmd->add_option("-o,--out", options->out,
                  "Output folder: OUT/<robot id>/mesh.<format>, stats.json")
      ->required();
  cmd->add_option("--robot", options->robots, "Robot id to fuse (repeatable; default: all)");
  cmd->add_option("--poses", options->poses, "Trajectory to fuse at: groundtruth or odometry")
      ->check(CLI::IsMember({"groundtruth", "odometry"}))
      ->capture_default_str();
  cmd->add_option("--voxel", options->tsdf.voxel_size, "Voxel size, metres")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--trunc", options->tsdf.truncation, "Truncation distance, metres")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--min-depth", options->tsdf.min_depth, "Ignore nearer depth, metres")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--max-depth", options->tsdf.max_depth, "Ignore farther depth, metres")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--max-weight", options->tsdf.max_weight, "Cap of a voxel's accumulated weight")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--weighting", options->weighting,
                  "constant, or inverse-square (Voxblox 1/z^2 with drop-off behind the surface)")
      ->check(CLI::IsMember({"constant", "inverse-square"}))
      ->capture_default_str();
  cmd->add_flag("--carve", options->tsdf.carve_free_space,
                "Also update voxels farther than the truncation in front of the surface");
  cmd->add_option("--min-weight", options->meshing.min_weight,
                  "Drop faces with a corner of lower weight")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--format", options->format, "Mesh format: ply or obj")
      ->check(CLI::IsMember({"ply", "obj"}))
      ->capture_default_str();
  cmd->add_flag(
      "--no-color", [options](std::int64_t) { options->tsdf.integrate_color = false; },
      "Do not fuse colour");
  cmd->add_option("--every", options->every, "Use one frame in N")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--max-frames", options->max_frames, "Stop after N frames per robot (0: all)")
      ->capture_default_str();
  cmd->callback([options, &exit_code] {
    options->tsdf.weighting = options->weighting == "inverse-square"
                                  ? tsdf::Weighting::kInverseSquareDepth
                                  : tsdf::Weighting::kConstant;
    if (!(options->tsdf.truncation > options->tsdf.voxel_size)) {
      throw InputError("--trunc must be larger than --voxel");
    }
    if (!(options->tsdf.max_depth > options->tsdf.min_depth)) {
      throw InputError("--max-depth must be larger than --min-depth");
    }
    run_map(*options);
    exit_code = 0;
  });
}

}  // namespace mm::app
