#include "multimesh/data/mesh.h"

#include <Eigen/Geometry>

namespace mm {

void append_mesh(TriangleMesh& mesh, const TriangleMesh& other) {
  const std::size_t n_before = mesh.vertices.size();
  const bool was_empty = n_before == 0;
  const Eigen::Vector3i offset = Eigen::Vector3i::Constant(static_cast<int>(n_before));

  // Normals survive only if both sides have them (an empty mesh counts as agreeing).
  const bool keep_normals = (was_empty || mesh.has_normals()) && other.has_normals();
  if (!keep_normals) {
    mesh.normals.clear();
  } else {
    mesh.normals.insert(mesh.normals.end(), other.normals.begin(), other.normals.end());
  }
  const Rgb8 grey(128, 128, 128);
  if (mesh.has_colors() || other.has_colors()) {
    mesh.colors.resize(n_before, grey);
    if (other.has_colors()) {
      mesh.colors.insert(mesh.colors.end(), other.colors.begin(), other.colors.end());
    } else {
      mesh.colors.resize(n_before + other.vertices.size(), grey);
    }
  }
  if (mesh.has_robot_ids() || other.has_robot_ids()) {
    mesh.robot_ids.resize(n_before, 0);
    if (other.has_robot_ids()) {
      mesh.robot_ids.insert(mesh.robot_ids.end(), other.robot_ids.begin(), other.robot_ids.end());
    } else {
      mesh.robot_ids.resize(n_before + other.vertices.size(), 0);
    }
  }
  mesh.vertices.insert(mesh.vertices.end(), other.vertices.begin(), other.vertices.end());
  // insert grows the capacity geometrically; reserving exactly the new size made every append
  // copy the whole mesh, quadratic in the number of pieces (a robot's sub-maps on a long path).
  const std::size_t first = mesh.triangles.size();
  mesh.triangles.insert(mesh.triangles.end(), other.triangles.begin(), other.triangles.end());
  for (std::size_t t = first; t < mesh.triangles.size(); ++t) mesh.triangles[t] += offset;
}

void compute_vertex_normals(TriangleMesh& mesh) {
  mesh.normals.assign(mesh.vertices.size(), Eigen::Vector3f::Zero());
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Eigen::Vector3f& a = mesh.vertices[t[0]];
    const Eigen::Vector3f& b = mesh.vertices[t[1]];
    const Eigen::Vector3f& c = mesh.vertices[t[2]];
    // The cross product's length is twice the area: summing it weights each face by its area.
    const Eigen::Vector3f face = (b - a).cross(c - a);
    for (int k = 0; k < 3; ++k) mesh.normals[t[k]] += face;
  }
  for (Eigen::Vector3f& n : mesh.normals) {
    const float len = n.norm();
    n = len > 0 ? Eigen::Vector3f(n / len) : Eigen::Vector3f::UnitZ();
  }
}

}  // namespace mm
