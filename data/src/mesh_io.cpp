// read_mesh / write_mesh: the format by extension. PLY goes through our own reader and writer
// (assimp's PLY importer drops robot_id, so merged maps would not round-trip, and is ~5x slower);
// OBJ is written by our code and read, like every other format, through assimp (which re-orders
// OBJ vertices by first use in the faces: same geometry, other indices).

#include <algorithm>
#include <cctype>
#include <string>

#include "mesh_formats.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"

namespace mm {
namespace fs = std::filesystem;

namespace {

std::string lower_extension(const fs::path& file) {
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

}  // namespace

MeshFormat mesh_format_of(const fs::path& file) {
  const std::string ext = lower_extension(file);
  if (ext == ".ply") return MeshFormat::kPly;
  if (ext == ".obj") return MeshFormat::kObj;
  throw InputError(file, "unknown mesh format '" + ext + "' (expected .ply or .obj)");
}

void write_mesh(const fs::path& file, const TriangleMesh& mesh) {
  MeshFormat format;
  try {
    format = mesh_format_of(file);
  } catch (const InputError&) {
    throw OutputError(file,
                      "cannot write a mesh as '" + lower_extension(file) + "': use .ply or .obj");
  }
  detail::check_mesh_for_writing(file, mesh);
  if (format == MeshFormat::kPly) {
    detail::write_ply(file, mesh);
  } else {
    detail::write_obj(file, mesh);
  }
}

TriangleMesh read_mesh(const fs::path& file) {
  if (lower_extension(file) == ".ply") return detail::read_ply(file);
  return detail::read_with_assimp(file);
}

}  // namespace mm
