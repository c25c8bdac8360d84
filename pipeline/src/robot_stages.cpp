#include "multimesh/pipeline/robot_stages.h"

#include <algorithm>
#include <cstdio>
#include <string>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/sequence.h"
#include "multimesh/data/stopwatch.h"

namespace mm::pipeline {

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

std::filesystem::path submap_file(const std::filesystem::path& folder, std::size_t k) {
  char name[32];
  std::snprintf(name, sizeof name, "%05zu.ply", k);
  return folder / name;
}

TriangleMesh submap_mesh(const FusedMap& fused, std::size_t k) {
  const Submap& s = fused.submaps.at(k);
  if (!fused.submap_folder.empty()) {
    TriangleMesh piece = read_mesh(submap_file(fused.submap_folder, k));
    // The file must be the sub-map fusion made: one of another run's would be placed by this
    // run's deformation and registrations.
    if (piece.num_vertices() != s.end_vertex - s.first_vertex ||
        piece.num_triangles() != s.end_triangle - s.first_triangle) {
      throw OutputError(
          submap_file(fused.submap_folder, k),
          "this sub-map's mesh is not the one fused: " + std::to_string(piece.num_triangles()) +
              " triangles, expected " + std::to_string(s.end_triangle - s.first_triangle));
    }
    return piece;
  }
  const TriangleMesh& mesh = fused.mesh;
  TriangleMesh piece;
  const auto v0 = static_cast<std::ptrdiff_t>(s.first_vertex);
  const auto v1 = static_cast<std::ptrdiff_t>(s.end_vertex);
  piece.vertices.assign(mesh.vertices.begin() + v0, mesh.vertices.begin() + v1);
  if (mesh.has_colors()) piece.colors.assign(mesh.colors.begin() + v0, mesh.colors.begin() + v1);
  if (mesh.has_normals()) {
    piece.normals.assign(mesh.normals.begin() + v0, mesh.normals.begin() + v1);
  }
  const Eigen::Vector3i offset = Eigen::Vector3i::Constant(static_cast<int>(s.first_vertex));
  piece.triangles.reserve(s.end_triangle - s.first_triangle);
  for (std::size_t t = s.first_triangle; t < s.end_triangle; ++t) {
    piece.triangles.push_back(mesh.triangles[t] - offset);
  }
  return piece;
}

TriangleMesh whole_mesh(const FusedMap& fused) {
  if (fused.submap_folder.empty()) return fused.mesh;
  TriangleMesh whole;
  for (std::size_t k = 0; k < fused.submaps.size(); ++k) {
    const Submap& s = fused.submaps[k];
    // An empty sub-map adds nothing (append_mesh would take its missing normals for all).
    if (s.end_vertex > s.first_vertex) append_mesh(whole, submap_mesh(fused, k));
  }
  return whole;
}

std::size_t triangle_count(const FusedMap& fused) {
  return fused.submaps.empty() ? 0 : fused.submaps.back().end_triangle;
}

namespace {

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

SubmapDeformation deform_submaps(const FusedMap& fused,
                                 const std::vector<deform::Keyframe>& keyframes,
                                 const PinholeCamera& camera,
                                 const deform::DeformationOptions& options) {
  SubmapDeformation out;
  const Stopwatch watch;
  for (std::size_t k = 0; k < fused.submaps.size(); ++k) {
    const Submap& s = fused.submaps[k];
    if (s.end_vertex == s.first_vertex) {
      out.graphs.emplace_back();
      continue;
    }
    deform::DeformationGraph graph = deform::DeformationGraph::build(
        submap_mesh(fused, k), keyframes_of(keyframes, s), camera, options);
    graph.optimize();
    add_stats(graph.stats(), out.stats);
    out.graphs.emplace_back(std::move(graph));
  }
  out.seconds = watch.seconds();
  return out;
}

TriangleMesh deformed_submap(const FusedMap& fused, const SubmapDeformation& deformation,
                             std::size_t k) {
  TriangleMesh piece = submap_mesh(fused, k);
  if (!deformation.graphs.empty() && deformation.graphs.at(k)) {
    deformation.graphs[k]->deform_in_place(piece, 0, piece.num_vertices());
  }
  return piece;
}

TriangleMesh deformed_mesh(const FusedMap& fused, const SubmapDeformation& deformation) {
  TriangleMesh out = whole_mesh(fused);
  if (deformation.graphs.empty()) return out;
  for (std::size_t k = 0; k < fused.submaps.size(); ++k) {
    const Submap& s = fused.submaps[k];
    if (deformation.graphs.at(k)) {
      deformation.graphs[k]->deform_in_place(out, s.first_vertex, s.end_vertex);
    }
  }
  return out;
}

DeformedMap deform_robot(const FusedMap& fused, const std::vector<deform::Keyframe>& keyframes,
                         const PinholeCamera& camera, const deform::DeformationOptions& options) {
  const Stopwatch watch;
  const SubmapDeformation deformation = deform_submaps(fused, keyframes, camera, options);
  DeformedMap out;
  out.mesh = deformed_mesh(fused, deformation);
  out.stats = deformation.stats;
  out.seconds = watch.seconds();
  return out;
}

}  // namespace mm::pipeline
