#pragma once
// Private to data/: the mesh readers and writers behind read_mesh / write_mesh (mesh_io.cpp).

#include <filesystem>

#include "multimesh/data/mesh.h"

namespace mm::detail {

/// Binary little-endian PLY, written by our own code (ply_writer.cpp).
void write_ply(const std::filesystem::path& file, const TriangleMesh& mesh);
/// PLY (ascii, binary little- or big-endian), read by our own code (ply_reader.cpp): assimp's PLY
/// importer drops the robot_id property and is about 5x slower.
TriangleMesh read_ply(const std::filesystem::path& file);

/// Wavefront OBJ with `v x y z r g b` vertex colours (obj_writer.cpp).
void write_obj(const std::filesystem::path& file, const TriangleMesh& mesh);
/// OBJ and any other format assimp imports, all of its meshes merged into one (assimp_reader.cpp).
TriangleMesh read_with_assimp(const std::filesystem::path& file);

/// Throws OutputError unless every attribute has one entry per vertex and every index is in range.
void check_mesh_for_writing(const std::filesystem::path& file, const TriangleMesh& mesh);

}  // namespace mm::detail
