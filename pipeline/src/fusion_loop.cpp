// The one fusion loop (robot_stages.h: fuse_robot): frames in, sub-map meshes out.

#include <spdlog/spdlog.h>

#include <algorithm>
#include <memory>

#include "multimesh/data/error.h"
#include "multimesh/data/frame_prefetcher.h"
#include "multimesh/data/progress.h"
#include "multimesh/data/sequence.h"
#include "multimesh/data/stopwatch.h"
#include "multimesh/meshing/marching_cubes.h"
#include "multimesh/pipeline/robot_stages.h"
#include "multimesh/tsdf/tsdf_volume.h"

namespace mm::pipeline {
namespace {

/// Meshes `volume` and appends the result to `out` as a sub-map of frames [first, last].
void close_submap(const tsdf::TsdfVolume& volume, const FusionConfig& config, double first_stamp,
                  double last_stamp, FusedMap& out) {
  const Stopwatch watch;
  meshing::MeshingOptions meshing_options;
  meshing_options.min_weight = static_cast<float>(config.min_weight);
  meshing_options.colors = config.tsdf.integrate_color;
  const TriangleMesh piece = meshing::extract_mesh(volume, meshing_options);
  Submap submap;
  submap.first_stamp = first_stamp;
  submap.last_stamp = last_stamp;
  submap.first_vertex = out.mesh.num_vertices();
  submap.first_triangle = out.mesh.num_triangles();
  // An empty piece is not appended: append_mesh would take its missing normals for all.
  if (piece.num_vertices() > 0) append_mesh(out.mesh, piece);
  submap.end_vertex = out.mesh.num_vertices();
  submap.end_triangle = out.mesh.num_triangles();
  out.submaps.push_back(submap);
  out.active_voxels += volume.active_voxels();
  out.blocks += volume.blocks();
  out.memory_bytes = std::max(out.memory_bytes, volume.memory_bytes());
  out.mesh_seconds += watch.seconds();
}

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

void check_some_frame_fused(const RobotRecording& robot, const FusedMap& out) {
  if (out.frames.fused > 0) return;
  const FrameCounts& f = out.frames;
  throw InputError(robot.sequence_dir / "depth.txt",
                   "robot " + robot.id + ": no frame could be used (" + std::to_string(f.visited) +
                       " visited: " + std::to_string(f.no_pose) + " without a pose, " +
                       std::to_string(f.unreadable) + " unreadable, " +
                       std::to_string(f.non_finite_pose) + " with a non-finite pose, " +
                       std::to_string(f.no_depth_in_range) + " with no depth in range)");
}

}  // namespace

FusedMap fuse_robot(const RobotRecording& robot, const Trajectory& poses,
                    const FusionConfig& config, const std::string& label,
                    const std::vector<double>& segment_starts) {
  FusedMap out;
  SequenceReader::Options reader_options;
  reader_options.load_color = config.tsdf.integrate_color;
  reader_options.every = config.every;
  reader_options.max_frames = config.max_frames;
  SequenceReader reader(robot, poses, reader_options);
  auto volume = std::make_unique<tsdf::TsdfVolume>(config.tsdf);
  double submap_first = 0, submap_path = 0;
  auto next_segment = segment_starts.begin();
  Eigen::Vector3d last_position = Eigen::Vector3d::Zero();
  {
    Progress progress(label, reader.frames_to_visit());
    FramePrefetcher prefetcher(reader);
    Frame frame;
    while (next_usable_frame(prefetcher, robot, progress, out, frame)) {
      const Eigen::Vector3d position = frame.T_world_camera.translation();
      if (out.fused_stamps.empty()) {
        submap_first = frame.timestamp;
      } else {
        submap_path += (position - last_position).norm();
        bool new_segment = false;
        while (next_segment != segment_starts.end() && *next_segment <= frame.timestamp) {
          new_segment = true;
          ++next_segment;
        }
        if (new_segment || (config.submap_length > 0 && submap_path >= config.submap_length)) {
          close_submap(*volume, config, submap_first, out.fused_stamps.back(), out);
          volume = std::make_unique<tsdf::TsdfVolume>(config.tsdf);
          submap_first = frame.timestamp;
          submap_path = 0;
        }
      }
      const ColorImage* color = matching_color(frame);
      if (frame.color && !color) ++out.frames.without_color;
      const Stopwatch integrate;
      const tsdf::IntegrationStats stats =
          volume->integrate(frame.depth, color, robot.camera, frame.T_world_camera);
      out.integrate_seconds += integrate.seconds();
      progress.advance();
      if (stats.valid_pixels == 0) {
        ++out.frames.no_depth_in_range;
        continue;
      }
      last_position = position;
      out.fused_stamps.push_back(frame.timestamp);
      ++out.frames.fused;
    }
    progress.finish();
  }
  if (out.frames.no_pose > 0) {
    spdlog::info("robot {}: {} frames had no pose, e.g. {}", robot.id, out.frames.no_pose,
                 reader.skip_reasons().front());
  }
  check_some_frame_fused(robot, out);
  close_submap(*volume, config, submap_first, out.fused_stamps.back(), out);
  return out;
}

}  // namespace mm::pipeline
