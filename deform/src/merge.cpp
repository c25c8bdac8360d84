#include "multimesh/deform/merge.h"

#include <array>
#include <limits>
#include <string>

#include "multimesh/data/error.h"

namespace mm::deform {

Rgb8 robot_color(std::size_t robot_index) {
  // Tableau 10: distinct hues that stay apart for colour-blind viewers too.
  static const std::array<Rgb8, 10> palette = {
      Rgb8(31, 119, 180),  Rgb8(255, 127, 14), Rgb8(44, 160, 44),   Rgb8(214, 39, 40),
      Rgb8(148, 103, 189), Rgb8(140, 86, 75),  Rgb8(227, 119, 194), Rgb8(127, 127, 127),
      Rgb8(188, 189, 34),  Rgb8(23, 190, 207)};
  return palette[robot_index % palette.size()];
}

namespace {

/// merge_robot_meshes; with kRelease each input is freed once it is copied, so that the inputs
/// and the merged mesh are not all held at once.
template <bool kRelease, typename Meshes>
TriangleMesh concatenate(Meshes& meshes, const MergeOptions& options) {
  if (meshes.size() > std::numeric_limits<std::uint16_t>::max() + std::size_t{1}) {
    throw InputError("merge: " + std::to_string(meshes.size()) +
                     " meshes, but robot ids are 16-bit (at most 65536 robots)");
  }
  std::size_t vertices = 0, triangles = 0;
  bool any_colors = options.color_by_robot, all_normals = true;
  for (std::size_t r = 0; r < meshes.size(); ++r) {
    const TriangleMesh& mesh = meshes[r];
    vertices += mesh.num_vertices();
    triangles += mesh.num_triangles();
    if (mesh.num_vertices() == 0) continue;
    any_colors = any_colors || mesh.colors.size() == mesh.num_vertices();
    all_normals = all_normals && mesh.normals.size() == mesh.num_vertices();
    for (const Eigen::Vector3i& t : mesh.triangles) {
      if ((t.array() < 0).any() || (t.array() >= static_cast<int>(mesh.num_vertices())).any()) {
        throw InputError("merge: mesh of robot " + std::to_string(r) +
                         " has a triangle indexing a missing vertex");
      }
    }
  }
  if (vertices > static_cast<std::size_t>(std::numeric_limits<int>::max())) {
    throw InputError("merge: " + std::to_string(vertices) + " vertices exceed 32-bit indices");
  }

  TriangleMesh merged;
  merged.vertices.reserve(vertices);
  merged.triangles.reserve(triangles);
  merged.robot_ids.reserve(vertices);
  if (any_colors) merged.colors.reserve(vertices);
  if (all_normals && vertices > 0) merged.normals.reserve(vertices);
  const Rgb8 grey(128, 128, 128);
  for (std::size_t r = 0; r < meshes.size(); ++r) {
    const TriangleMesh& mesh = meshes[r];
    const int offset = static_cast<int>(merged.vertices.size());
    merged.vertices.insert(merged.vertices.end(), mesh.vertices.begin(), mesh.vertices.end());
    merged.robot_ids.insert(merged.robot_ids.end(), mesh.num_vertices(),
                            static_cast<std::uint16_t>(r));
    if (options.color_by_robot) {
      merged.colors.insert(merged.colors.end(), mesh.num_vertices(), robot_color(r));
    } else if (any_colors) {
      if (mesh.colors.size() == mesh.num_vertices()) {
        merged.colors.insert(merged.colors.end(), mesh.colors.begin(), mesh.colors.end());
      } else {
        merged.colors.insert(merged.colors.end(), mesh.num_vertices(), grey);
      }
    }
    if (all_normals) {
      merged.normals.insert(merged.normals.end(), mesh.normals.begin(), mesh.normals.end());
    }
    for (const Eigen::Vector3i& t : mesh.triangles) {
      merged.triangles.push_back(t + Eigen::Vector3i::Constant(offset));
    }
    if constexpr (kRelease) meshes[r] = TriangleMesh();
  }
  if (merged.normals.size() != merged.vertices.size()) merged.normals.clear();
  return merged;
}

}  // namespace

TriangleMesh merge_robot_meshes(const std::vector<TriangleMesh>& meshes,
                                const MergeOptions& options) {
  return concatenate<false>(meshes, options);
}

TriangleMesh merge_robot_meshes(std::vector<TriangleMesh>&& meshes, const MergeOptions& options) {
  return concatenate<true>(meshes, options);
}

}  // namespace mm::deform
