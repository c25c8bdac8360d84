// Wavefront OBJ. Vertex colours use the common `v x y z r g b` extension (MeshLab, assimp, Open3D
// read it); OBJ has no per-vertex robot id, so merged maps that need one are written as PLY.

#include <spdlog/spdlog.h>

#include <cstdio>
#include <fstream>
#include <string>

#include "mesh_formats.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"

namespace mm::detail {
namespace fs = std::filesystem;

namespace {

std::string obj_text(const TriangleMesh& mesh) {
  std::string text = "# written by multimesh\n";
  text.reserve(mesh.num_vertices() * 80 + mesh.num_triangles() * 30);
  char line[256];
  for (std::size_t i = 0; i < mesh.num_vertices(); ++i) {
    const Eigen::Vector3f& v = mesh.vertices[i];
    // %.9g is the shortest precision that round-trips every float exactly.
    int n = std::snprintf(line, sizeof line, "v %.9g %.9g %.9g", v.x(), v.y(), v.z());
    if (mesh.has_colors()) {
      const Rgb8& c = mesh.colors[i];
      // Six digits of c/255 give back c exactly when rounded to the nearest 1/255.
      n += std::snprintf(line + n, sizeof line - n, " %.6g %.6g %.6g", c[0] / 255.0, c[1] / 255.0,
                         c[2] / 255.0);
    }
    text.append(line, std::size_t(n));
    text += '\n';
  }
  if (mesh.has_normals()) {
    for (const Eigen::Vector3f& v : mesh.normals) {
      const int n = std::snprintf(line, sizeof line, "vn %.9g %.9g %.9g\n", v.x(), v.y(), v.z());
      text.append(line, std::size_t(n));
    }
  }
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const int a = t[0] + 1, b = t[1] + 1, c = t[2] + 1;  // OBJ indices are 1-based
    const int n = mesh.has_normals() ? std::snprintf(line, sizeof line, "f %d//%d %d//%d %d//%d\n",
                                                     a, a, b, b, c, c)
                                     : std::snprintf(line, sizeof line, "f %d %d %d\n", a, b, c);
    text.append(line, std::size_t(n));
  }
  return text;
}

}  // namespace

void write_obj(const fs::path& file, const TriangleMesh& mesh) {
  if (mesh.has_robot_ids()) {
    spdlog::warn("{}: OBJ cannot hold per-vertex robot ids; they are not written (use .ply)",
                 file.string());
  }
  write_text_file_atomically(file, obj_text(mesh));
}

}  // namespace mm::detail
