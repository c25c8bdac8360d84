#include "multimesh/pipeline/robot_stages.h"

#include <algorithm>
#include <chrono>
#include <memory>

#include "multimesh/data/progress.h"
#include "multimesh/data/sequence.h"
#include "multimesh/meshing/marching_cubes.h"
#include "multimesh/tsdf/tsdf_volume.h"

namespace mm::pipeline {
namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

/// Meshes `volume` and appends the result to `out` as a sub-map of frames [first, last].
void close_submap(const tsdf::TsdfVolume& volume, const FusionConfig& config, double first_stamp,
                  double last_stamp, FusedMap& out) {
  const auto start = Clock::now();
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
  out.memory_bytes = std::max(out.memory_bytes, volume.memory_bytes());
  out.mesh_seconds += seconds_since(start);
}

}  // namespace

FusedMap fuse_robot(const RobotRecording& robot, const Trajectory& poses,
                    const FusionConfig& config, const std::string& label) {
  FusedMap out;
  SequenceReader::Options reader_options;
  reader_options.load_color = config.tsdf.integrate_color;
  reader_options.every = config.every;
  reader_options.max_frames = config.max_frames;
  SequenceReader reader(robot, poses, reader_options);
  auto volume = std::make_unique<tsdf::TsdfVolume>(config.tsdf);
  double submap_first = 0, submap_path = 0;
  Eigen::Vector3d last_position = Eigen::Vector3d::Zero();
  const auto start = Clock::now();
  {
    Progress progress(label, reader.frames_to_visit());
    Frame frame;
    while (reader.next(frame)) {
      const Eigen::Vector3d position = frame.T_world_camera.translation();
      if (out.fused_stamps.empty()) {
        submap_first = frame.timestamp;
      } else {
        submap_path += (position - last_position).norm();
        if (config.submap_length > 0 && submap_path >= config.submap_length) {
          close_submap(*volume, config, submap_first, out.fused_stamps.back(), out);
          volume = std::make_unique<tsdf::TsdfVolume>(config.tsdf);
          submap_first = frame.timestamp;
          submap_path = 0;
        }
      }
      last_position = position;
      const ColorImage* color =
          frame.color && frame.color->width == frame.depth.width ? &*frame.color : nullptr;
      volume->integrate(frame.depth, color, robot.camera, frame.T_world_camera);
      out.fused_stamps.push_back(frame.timestamp);
      progress.advance();
    }
    progress.finish();
  }
  out.frames_skipped = reader.frames_skipped();
  if (!out.fused_stamps.empty()) {
    close_submap(*volume, config, submap_first, out.fused_stamps.back(), out);
  }
  // Integration time without the sub-maps' meshing, which ran inside the loop.
  out.integrate_seconds = seconds_since(start) - out.mesh_seconds;
  return out;
}

Trajectory poses_at_depth_stamps(const RobotRecording& robot, const Trajectory& trajectory) {
  std::vector<StampedPose> poses;
  for (const ImageEntry& e : read_image_list(robot.sequence_dir / "depth.txt")) {
    if (auto p = trajectory.at(e.timestamp)) poses.push_back({e.timestamp, *p});
  }
  return Trajectory(std::move(poses));
}

std::vector<double> choose_keyframes(const Trajectory& odometry,
                                     const std::vector<double>& fused_stamps,
                                     const deform::KeyframeSelection& selection) {
  std::vector<StampedPose> poses;
  for (double s : fused_stamps) {
    if (auto p = odometry.at(s)) poses.push_back({s, *p});
  }
  const Trajectory fused(poses);
  std::vector<double> stamps;
  for (std::size_t i : deform::select_keyframes(fused, selection)) {
    stamps.push_back(fused.poses()[i].timestamp);
  }
  return stamps;
}

namespace {

/// Vertices [first_vertex, end_vertex) and their triangles of `mesh`, re-indexed from 0: what a
/// deformation graph is built from (positions and connectivity only).
TriangleMesh submap_mesh(const TriangleMesh& mesh, const Submap& s) {
  TriangleMesh piece;
  const auto v0 = static_cast<std::ptrdiff_t>(s.first_vertex);
  const auto v1 = static_cast<std::ptrdiff_t>(s.end_vertex);
  piece.vertices.assign(mesh.vertices.begin() + v0, mesh.vertices.begin() + v1);
  const Eigen::Vector3i offset = Eigen::Vector3i::Constant(static_cast<int>(s.first_vertex));
  piece.triangles.reserve(s.end_triangle - s.first_triangle);
  for (std::size_t t = s.first_triangle; t < s.end_triangle; ++t) {
    piece.triangles.push_back(mesh.triangles[t] - offset);
  }
  return piece;
}

/// The keyframes inside [first, last]: the poses that saw the sub-map. If there is none (a sub-map
/// shorter than the keyframe spacing), the keyframe nearest in time to its span.
std::vector<deform::Keyframe> keyframes_of(const std::vector<deform::Keyframe>& keyframes,
                                           const Submap& s) {
  std::vector<deform::Keyframe> inside;
  for (const deform::Keyframe& kf : keyframes) {
    if (kf.timestamp >= s.first_stamp && kf.timestamp <= s.last_stamp) inside.push_back(kf);
  }
  if (!inside.empty() || keyframes.empty()) return inside;
  const auto gap = [&](const deform::Keyframe& kf) {
    return kf.timestamp < s.first_stamp ? s.first_stamp - kf.timestamp
                                        : kf.timestamp - s.last_stamp;
  };
  return {*std::min_element(keyframes.begin(), keyframes.end(),
                            [&](const auto& a, const auto& b) { return gap(a) < gap(b); })};
}

void add_stats(const deform::DeformationStats& s, deform::DeformationStats& total) {
  const bool first = total.num_keyframes == 0;
  total.num_nodes += s.num_nodes;
  total.num_edges += s.num_edges;
  total.num_keyframes += s.num_keyframes;
  total.num_observations += s.num_observations;
  total.num_fallback_observations += s.num_fallback_observations;
  total.iterations = std::max(total.iterations, s.iterations);
  total.initial_cost += s.initial_cost;
  total.final_cost += s.final_cost;
  total.converged = (first || total.converged) && s.converged;
  total.build_seconds += s.build_seconds;
  total.optimize_seconds += s.optimize_seconds;
}

}  // namespace

DeformedMap deform_robot(const FusedMap& fused, const std::vector<deform::Keyframe>& keyframes,
                         const PinholeCamera& camera, const deform::DeformationOptions& options) {
  DeformedMap out;
  const auto start = Clock::now();
  out.mesh = fused.mesh;
  for (const Submap& s : fused.submaps) {
    if (s.end_vertex == s.first_vertex) continue;
    deform::DeformationGraph graph = deform::DeformationGraph::build(
        submap_mesh(fused.mesh, s), keyframes_of(keyframes, s), camera, options);
    graph.optimize();
    graph.deform_in_place(out.mesh, s.first_vertex, s.end_vertex);
    add_stats(graph.stats(), out.stats);
  }
  out.seconds = seconds_since(start);
  return out;
}

}  // namespace mm::pipeline
