// The one fusion loop (robot_stages.h: fuse_robot): frames in, sub-map meshes out.

#include <spdlog/spdlog.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <cassert>
#include <memory>
#include <optional>

#include "multimesh/data/error.h"
#include "multimesh/data/frame_prefetcher.h"
#include "multimesh/data/io.h"
#include "multimesh/data/progress.h"
#include "multimesh/data/sequence.h"
#include "multimesh/data/stopwatch.h"
#include "multimesh/meshing/marching_cubes.h"
#include "multimesh/pipeline/robot_stages.h"
#include "multimesh/tsdf/tsdf_volume.h"
#include "outputs.h"

namespace mm::pipeline {
namespace {

meshing::MeshingOptions submap_meshing(const FusionConfig& config) {
  meshing::MeshingOptions options;
  options.min_weight = static_cast<float>(config.min_weight);
  options.colors = config.tsdf.integrate_color;
  return options;
}

/// The sub-maps' meshes and sizes, as FusedMap holds them: appended to one mesh, or with a
/// `folder`, each written to its own file there and let go.
struct SubmapMeshes {
  std::filesystem::path folder;
  TriangleMesh mesh;
  std::vector<Submap> submaps;
  std::size_t vertices = 0, triangles = 0;  ///< of all sub-maps so far
  std::size_t active_voxels = 0, blocks = 0, memory_bytes = 0;

  /// Meshes `volume` and appends the piece as a sub-map of frames [first, last].
  void append(const tsdf::TsdfVolume& volume, const meshing::MeshingOptions& options,
              double first_stamp, double last_stamp) {
    const TriangleMesh piece = meshing::extract_mesh(volume, options);
    Submap submap;
    submap.first_stamp = first_stamp;
    submap.last_stamp = last_stamp;
    submap.first_vertex = vertices;
    submap.first_triangle = triangles;
    vertices += piece.num_vertices();
    triangles += piece.num_triangles();
    if (!folder.empty()) {
      write_mesh(submap_file(folder, submaps.size()), piece);
    } else if (piece.num_vertices() > 0) {
      // An empty piece is not appended: append_mesh would take its missing normals for all.
      append_mesh(mesh, piece);
    }
    submap.end_vertex = vertices;
    submap.end_triangle = triangles;
    submaps.push_back(submap);
    active_voxels += volume.active_voxels();
    blocks += volume.blocks();
    memory_bytes = std::max(memory_bytes, volume.memory_bytes());
  }

  /// The meshes and sizes handed to the map they were made for.
  void move_into(FusedMap& map) {
    map.mesh = std::move(mesh);
    map.submaps = std::move(submaps);
    map.active_voxels = active_voxels;
    map.blocks = blocks;
    map.memory_bytes = memory_bytes;
  }
};

/// Closed sub-maps meshed, appended and freed in a TBB task while the loop fuses the next one's
/// frames: fusion leaves a core partly idle (it waits for frames and for its blocks' tails), and
/// meshing the sub-maps was a third of a robot's time, spent with fusion stopped. One task at a
/// time, each started after the one before has finished, so the sub-maps are appended in order and
/// the map is the one meshing in line gives; the loop touches the meshes only through take().
class SubmapMesher {
 public:
  SubmapMesher(const FusionConfig& config, const std::filesystem::path& folder)
      : options_(submap_meshing(config)) {
    meshes_.folder = folder;
  }
  SubmapMesher(const SubmapMesher&) = delete;
  SubmapMesher& operator=(const SubmapMesher&) = delete;
  ~SubmapMesher() {
    // A task is still pending only if fusion threw: its result is not wanted, but it runs to its
    // end (one sub-map's meshing). Not cancelled: cancelling the group would cut short the
    // parallel loops inside extract_mesh, whose serial code after them would then read
    // triangles never written.
    try {
      tasks_.wait();
    } catch (...) {
    }
  }

  /// Starts meshing `volume`, the sub-map of frames [first, last], once the one before is done.
  /// Returns the seconds it waited for that one.
  double start(std::unique_ptr<tsdf::TsdfVolume> volume, double first_stamp, double last_stamp) {
    const double waited = wait();
    // A shared_ptr: TBB copies the task's functor, and a unique_ptr would make it move-only.
    std::shared_ptr<tsdf::TsdfVolume> closing = std::move(volume);
    tasks_.run([this, closing, first_stamp, last_stamp] {
      meshes_.append(*closing, options_, first_stamp, last_stamp);
    });
    return waited;
  }

  /// Waits for the pending sub-map, if any (rethrowing what meshing threw); returns the seconds.
  double wait() {
    const Stopwatch watch;
    tasks_.wait();
    return watch.seconds();
  }

  /// Every sub-map started, meshed and appended, and `last` (frames [first, last]) after them.
  SubmapMeshes take(const tsdf::TsdfVolume& last, double first_stamp, double last_stamp) {
    wait();
    meshes_.append(last, options_, first_stamp, last_stamp);
    return std::move(meshes_);
  }

 private:
  meshing::MeshingOptions options_;
  SubmapMeshes meshes_;  // written only by the task, or after wait()
  tbb::task_group tasks_;
};

/// The next frame that can be fused, or false at the end. Frames without a pose, with an
/// unreadable image or a non-finite pose are counted and passed over.
bool next_usable_frame(FramePrefetcher& prefetcher, const RobotRecording& robot, Progress& progress,
                       FusedMap& out, Frame& frame) {
  for (;;) {
    const Stopwatch wait;
    FramePrefetcher::Item item = prefetcher.next();
    out.read_wait_seconds += wait.seconds();
    out.frames.no_pose += item.newly_skipped;
    out.frames.visited += item.newly_skipped;
    progress.advance(item.newly_skipped);
    if (!item.have && !item.error) return false;
    ++out.frames.visited;
    if (item.error) {
      try {
        std::rethrow_exception(item.error);
      } catch (const InputError& e) {
        // One bad file must not cost the whole recording: say which, go on with the next frame.
        spdlog::warn("skipped: {}", e.what());
        ++out.frames.unreadable;
        progress.advance();
        continue;
      }
    }
    if (!item.frame.T_world_camera.matrix().allFinite()) {
      spdlog::warn("{}: frame {} ({}): its pose is not finite, skipped",
                   (robot.sequence_dir / "depth.txt").string(), item.frame.index,
                   item.frame.depth_path);
      ++out.frames.non_finite_pose;
      progress.advance();
      continue;
    }
    frame = std::move(item.frame);
    return true;
  }
}

const ColorImage* matching_color(const Frame& frame) {
  if (!frame.color) return nullptr;
  const bool same_size =
      frame.color->width == frame.depth.width && frame.color->height == frame.depth.height;
  return same_size ? &*frame.color : nullptr;
}

/// The loop's state: frames go into the current TSDF, which becomes a sub-map (meshed and freed)
/// when the path since its first frame reaches config.submap_length or a segment starts.
class FusionLoop {
 public:
  /// With a `submap_folder`, the sub-maps' meshes go there, and with a `rider` every frame fused
  /// goes there too (fuse_robot).
  explicit FusionLoop(const FusionConfig& config, const std::filesystem::path& submap_folder = {},
                      RidingFusion* rider = nullptr)
      : config_(config),
        volume_(std::make_unique<tsdf::TsdfVolume>(config.tsdf)),
        rider_(rider),
        mesher_(config, submap_folder) {
    out_.submap_folder = submap_folder;
  }

  /// Fuses the frames `reader` gives (see fuse_robot), starting a sub-map at the first frame at
  /// or after each of `segment_starts`.
  void fuse(const RobotRecording& robot, SequenceReader& reader,
            const std::vector<double>& segment_starts, Progress& progress) {
    const FrameCounts before = out_.frames;
    auto next_segment = segment_starts.begin();
    {
      FramePrefetcher prefetcher(reader);
      Frame frame;
      while (next_usable_frame(prefetcher, robot, progress, out_, frame)) {
        bool new_segment = false;
        while (next_segment != segment_starts.end() && *next_segment <= frame.timestamp) {
          new_segment = true;
          ++next_segment;
        }
        integrate(robot, frame, new_segment, progress);
      }
    }
    const FrameCounts mine = counts_since(before);
    if (mine.fused == 0) throw_nothing_fused(robot, mine);
    if (mine.no_pose > 0 && !reader.skip_reasons().empty()) {
      notes_.push_back(fmt::format("robot {}: {} frames had no pose, e.g. {}", robot.id,
                                   mine.no_pose, reader.skip_reasons().front()));
    }
  }

  /// What fuse() noticed (frames without a pose), said once the progress line is finished.
  void log_notes() const {
    for (const std::string& note : notes_) spdlog::info("{}", note);
  }

  /// The map, its last sub-map closed.
  FusedMap finish() {
    const Stopwatch watch;
    SubmapMeshes meshes = mesher_.take(*volume_, submap_first_, out_.fused_stamps.back());
    out_.mesh_seconds += watch.seconds();
    meshes.move_into(out_);
    return std::move(out_);
  }

  static SequenceReader::Options reader_options(const FusionConfig& config) {
    SequenceReader::Options options;
    options.load_color = config.tsdf.integrate_color;
    options.every = config.every;
    options.max_frames = config.max_frames;
    return options;
  }

 private:
  void integrate(const RobotRecording& robot, const Frame& frame, bool new_segment,
                 Progress& progress) {
    const Eigen::Vector3d position = frame.T_world_camera.translation();
    if (out_.fused_stamps.empty()) {
      submap_first_ = frame.timestamp;
    } else {
      submap_path_ += (position - last_position_).norm();
      if (new_segment || (config_.submap_length > 0 && submap_path_ >= config_.submap_length)) {
        out_.mesh_seconds +=
            mesher_.start(std::move(volume_), submap_first_, out_.fused_stamps.back());
        volume_ = std::make_unique<tsdf::TsdfVolume>(config_.tsdf);
        submap_first_ = frame.timestamp;
        submap_path_ = 0;
      }
    }
    const ColorImage* color = matching_color(frame);
    if (frame.color && !color) ++out_.frames.without_color;
    const Stopwatch integrate;
    const tsdf::IntegrationStats stats =
        volume_->integrate(frame.depth, color, robot.camera, frame.T_world_camera);
    out_.integrate_seconds += integrate.seconds();
    if (rider_) rider_->fuse(frame);
    progress.advance();
    if (stats.valid_pixels == 0) {
      ++out_.frames.no_depth_in_range;
      return;
    }
    last_position_ = position;
    out_.fused_stamps.push_back(frame.timestamp);
    ++out_.frames.fused;
  }

  /// This recording's counts: the totals less what they were before it.
  FrameCounts counts_since(const FrameCounts& b) const {
    FrameCounts f = out_.frames;
    f.visited -= b.visited;
    f.fused -= b.fused;
    f.no_pose -= b.no_pose;
    f.unreadable -= b.unreadable;
    f.non_finite_pose -= b.non_finite_pose;
    f.no_depth_in_range -= b.no_depth_in_range;
    f.without_color -= b.without_color;
    return f;
  }

  [[noreturn]] static void throw_nothing_fused(const RobotRecording& robot, FrameCounts f) {
    throw InputError(robot.sequence_dir / "depth.txt",
                     "robot " + robot.id + ": no frame could be used (" +
                         std::to_string(f.visited) + " visited: " + std::to_string(f.no_pose) +
                         " without a pose, " + std::to_string(f.unreadable) + " unreadable, " +
                         std::to_string(f.non_finite_pose) + " with a non-finite pose, " +
                         std::to_string(f.no_depth_in_range) + " with no depth in range)");
  }

  FusionConfig config_;
  std::unique_ptr<tsdf::TsdfVolume> volume_;
  FusedMap out_;
  double submap_first_ = 0, submap_path_ = 0;
  Eigen::Vector3d last_position_ = Eigen::Vector3d::Zero();
  std::vector<std::string> notes_;
  RidingFusion* rider_ = nullptr;
  SubmapMesher mesher_;  // last: destroyed first, so no task outlives what it writes
};

/// The depth.txt indices of the frames fuse_recordings would fuse of `robot` at `poses`: those
/// with a finite pose, in order (their images are not read: one that cannot be read is skipped
/// there, and then missing here from what the rider fused).
std::vector<std::size_t> frames_with_poses(const RobotRecording& robot, const Trajectory& poses,
                                           const FusionConfig& config) {
  SequenceReader reader(robot, poses, FusionLoop::reader_options(config));
  std::vector<std::size_t> indices;
  while (const auto request = reader.next_to_load()) {
    if (request->pose.matrix().allFinite()) indices.push_back(request->index);
  }
  return indices;
}

}  // namespace

struct RidingFusion::State {
  explicit State(const FusionConfig& c) : config(c), volume(c.tsdf) {}

  /// Whether the recording being fused got exactly the frames it should have.
  void close_recording() {
    if (poses) complete = complete && fused_indices == expected_indices;
    fused_indices.clear();
  }

  FusionConfig config;
  tsdf::TsdfVolume volume;
  const Trajectory* poses = nullptr;
  PinholeCamera camera;
  std::vector<std::size_t> expected_indices, fused_indices;
  bool complete = true;
  double first_stamp = 0;
  FusedMap out;
};

RidingFusion::RidingFusion(const FusionConfig& config) : state_(std::make_unique<State>(config)) {}

RidingFusion::~RidingFusion() = default;

void RidingFusion::start(const RobotRecording& robot, const Trajectory& poses) {
  state_->close_recording();
  state_->poses = &poses;
  state_->camera = robot.camera;
  state_->expected_indices = frames_with_poses(robot, poses, state_->config);
}

void RidingFusion::fuse(const Frame& frame) {
  State& s = *state_;
  assert(s.poses && "RidingFusion::start before the first frame");
  const std::optional<Pose> pose = s.poses->at(frame.timestamp);
  if (!pose || !pose->matrix().allFinite()) return;
  s.fused_indices.push_back(frame.index);
  if (s.out.fused_stamps.empty()) s.first_stamp = frame.timestamp;
  const ColorImage* color = s.config.tsdf.integrate_color ? matching_color(frame) : nullptr;
  const Stopwatch watch;
  const tsdf::IntegrationStats stats = s.volume.integrate(frame.depth, color, s.camera, *pose);
  s.out.integrate_seconds += watch.seconds();
  ++s.out.frames.visited;
  if (stats.valid_pixels == 0) {
    ++s.out.frames.no_depth_in_range;
    return;
  }
  s.out.fused_stamps.push_back(frame.timestamp);
  ++s.out.frames.fused;
}

bool RidingFusion::complete() const {
  return state_->complete && state_->fused_indices == state_->expected_indices;
}

FusedMap RidingFusion::finish() {
  State& s = *state_;
  s.close_recording();
  s.poses = nullptr;
  const Stopwatch watch;
  SubmapMeshes meshes;
  const double last = s.out.fused_stamps.empty() ? s.first_stamp : s.out.fused_stamps.back();
  meshes.append(s.volume, submap_meshing(s.config), s.first_stamp, last);
  s.out.mesh_seconds = watch.seconds();
  meshes.move_into(s.out);
  return std::move(s.out);
}

FusedMap fuse_robot(const RobotRecording& robot, const Trajectory& poses,
                    const FusionConfig& config, const std::string& label,
                    const std::vector<double>& segment_starts,
                    const std::filesystem::path& submap_folder, RidingFusion* rider) {
  // A folder an earlier (or a killed) fusion left holds other sub-maps.
  if (!submap_folder.empty()) make_empty_folder(submap_folder);
  SequenceReader reader(robot, poses, FusionLoop::reader_options(config));
  FusionLoop loop(config, submap_folder, rider);
  Progress progress(label, reader.frames_to_visit());
  loop.fuse(robot, reader, segment_starts, progress);
  progress.finish();
  loop.log_notes();
  return loop.finish();
}

FusedMap fuse_recordings(const std::vector<PosedRecording>& recordings, const FusionConfig& config,
                         const std::string& label) {
  FusionConfig one_map = config;
  one_map.submap_length = 0;
  std::vector<SequenceReader> readers;
  std::size_t frames = 0;
  for (const PosedRecording& r : recordings) {
    readers.emplace_back(*r.recording, *r.poses, FusionLoop::reader_options(one_map));
    frames += readers.back().frames_to_visit();
  }
  FusionLoop loop(one_map);
  Progress progress(label, frames);
  for (std::size_t k = 0; k < recordings.size(); ++k) {
    loop.fuse(*recordings[k].recording, readers[k], {}, progress);
  }
  progress.finish();
  loop.log_notes();
  return loop.finish();
}

}  // namespace mm::pipeline
