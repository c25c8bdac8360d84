// Meshes in OBJ (and any other format assimp knows), merged into one TriangleMesh in the file's
// frame (node transforms applied).

#include <assimp/cimport.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <cmath>
#include <memory>

#include "mesh_formats.h"
#include "multimesh/data/error.h"

namespace mm::detail {
namespace fs = std::filesystem;

namespace {

std::uint8_t to_byte(float unit) {
  const float clamped = std::fmin(std::fmax(unit, 0.0f), 1.0f);
  return static_cast<std::uint8_t>(std::lround(clamped * 255.0f));
}

TriangleMesh convert(const aiMesh& in, const aiMatrix4x4& transform) {
  TriangleMesh out;
  const aiMatrix3x3 rotation(
      transform);  // normals: no translation (rigid or uniform scale assumed)
  const bool colored = in.HasVertexColors(0);
  for (unsigned i = 0; i < in.mNumVertices; ++i) {
    const aiVector3D p = transform * in.mVertices[i];
    out.vertices.emplace_back(p.x, p.y, p.z);
    if (in.HasNormals()) {
      aiVector3D n = rotation * in.mNormals[i];
      n.Normalize();
      out.normals.emplace_back(n.x, n.y, n.z);
    }
    if (colored) {
      const aiColor4D& c = in.mColors[0][i];
      out.colors.emplace_back(to_byte(c.r), to_byte(c.g), to_byte(c.b));
    }
  }
  for (unsigned f = 0; f < in.mNumFaces; ++f) {
    const aiFace& face = in.mFaces[f];
    // After aiProcess_Triangulate a face is a triangle, a line or a point: keep the triangles.
    if (face.mNumIndices != 3) continue;
    out.triangles.emplace_back(int(face.mIndices[0]), int(face.mIndices[1]), int(face.mIndices[2]));
  }
  return out;
}

void collect(const aiScene& scene, const aiNode& node, const aiMatrix4x4& parent,
             TriangleMesh& mesh) {
  const aiMatrix4x4 transform = parent * node.mTransformation;
  for (unsigned m = 0; m < node.mNumMeshes; ++m) {
    append_mesh(mesh, convert(*scene.mMeshes[node.mMeshes[m]], transform));
  }
  for (unsigned c = 0; c < node.mNumChildren; ++c) {
    collect(scene, *node.mChildren[c], transform, mesh);
  }
}

}  // namespace

TriangleMesh read_with_assimp(const fs::path& file) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) throw InputError(file, "mesh file not found");
  // JoinIdenticalVertices: importers emit one vertex per face corner; joining restores sharing.
  const std::unique_ptr<const aiScene, decltype(&aiReleaseImport)> scene(
      aiImportFile(file.string().c_str(), aiProcess_Triangulate | aiProcess_JoinIdenticalVertices),
      &aiReleaseImport);
  if (!scene || !scene->mRootNode) {
    throw InputError(file, std::string("cannot read the mesh: ") + aiGetErrorString());
  }
  TriangleMesh mesh;
  collect(*scene, *scene->mRootNode, aiMatrix4x4(), mesh);
  return mesh;
}

}  // namespace mm::detail
