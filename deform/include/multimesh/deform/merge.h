#pragma once
// The robots' corrected meshes in one world frame, as one mesh that remembers which robot each
// vertex came from.

#include <cstddef>
#include <vector>

#include "multimesh/data/mesh.h"

namespace mm::deform {

struct MergeOptions {
  /// Replace every vertex colour by its robot's colour (a fixed palette of 10 distinct colours,
  /// repeating after 10 robots).
  bool color_by_robot = false;
};

/// The colour a robot gets when colouring by robot.
Rgb8 robot_color(std::size_t robot_index);

/// Concatenates `meshes` (already in the world frame) in order; robot_ids[v] is the index in
/// `meshes` of the mesh vertex v came from. Colours are kept (grey for a mesh without colours,
/// unless no mesh has colours and color_by_robot is off); normals are kept if every non-empty mesh
/// has them. Triangles are re-indexed; nothing else changes. Throws InputError if there are more
/// than 65536 meshes or a mesh's triangle indexes a missing vertex (naming the mesh).
TriangleMesh merge_robot_meshes(const std::vector<TriangleMesh>& meshes,
                                const MergeOptions& options = {});
/// The same, freeing each of `meshes` as soon as it is copied: the robots' maps and their merge
/// are not held twice (on long recordings each is gigabytes).
TriangleMesh merge_robot_meshes(std::vector<TriangleMesh>&& meshes,
                                const MergeOptions& options = {});

}  // namespace mm::deform
