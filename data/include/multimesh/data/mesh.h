#pragma once
// Triangle mesh with per-vertex colour (and, for merged maps, the robot each vertex came from).

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace mm {

using Rgb8 = Eigen::Matrix<std::uint8_t, 3, 1>;

struct TriangleMesh {
  std::vector<Eigen::Vector3f> vertices;
  std::vector<Eigen::Vector3f> normals;   ///< empty, or one unit normal per vertex
  std::vector<Rgb8> colors;               ///< empty, or one colour per vertex
  std::vector<std::uint16_t> robot_ids;   ///< empty, or one robot index per vertex (merged maps)
  std::vector<Eigen::Vector3i> triangles; ///< counter-clockwise seen from the observed side

  std::size_t num_vertices() const { return vertices.size(); }
  std::size_t num_triangles() const { return triangles.size(); }
  bool has_normals() const { return !normals.empty(); }
  bool has_colors() const { return !colors.empty(); }
  bool has_robot_ids() const { return !robot_ids.empty(); }
};

/// Appends `other` to `mesh`, offsetting its triangle indices. Attributes present in only one of the
/// two are dropped (normals) or filled (colours grey, robot ids 0) so that the result stays consistent.
void append_mesh(TriangleMesh& mesh, const TriangleMesh& other);

/// Recomputes area-weighted vertex normals from the triangles' winding.
void compute_vertex_normals(TriangleMesh& mesh);

}  // namespace mm
