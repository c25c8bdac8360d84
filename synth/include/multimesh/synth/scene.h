#pragma once
// A procedural indoor scene for the synthetic dataset: a room of a few metres (floor and four
// walls, open at the top so overview pictures look in), tables, cabinets, boxes and pillars. Every
// surface is cut into small flat-coloured cells with random brightness and coloured posters, so
// that images have corners and edges for feature matching. World frame: z up, floor at z = 0.

#include <cstdint>

#include "multimesh/data/mesh.h"

namespace mm::synth {

struct SceneOptions {
  double length_m = 7.0;  ///< room extent along x
  double width_m = 5.5;   ///< along y
  double wall_height_m = 2.5;
  double cell_m = 0.06;  ///< texture cell size (and tessellation)
};

/// Deterministic for a seed: the seed jitters furniture by a few centimetres and picks colours.
/// Triangles wind counter-clockwise seen from the side the robots see (TriangleMesh's convention).
TriangleMesh make_indoor_scene(const SceneOptions& options, std::uint64_t seed);

/// Axis-aligned box [lo, hi] seen from outside, cells of about `cell_m` with colour `base` varied
/// per cell. Exposed for tests and benchmarks that need an analytic shape.
void add_box(TriangleMesh& mesh, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
             const Eigen::Vector3d& base_rgb, double cell_m, std::uint64_t seed);

}  // namespace mm::synth
