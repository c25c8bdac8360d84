#pragma once
// The building blocks the procedural scenes share (scene.cpp, fusion_scenes.cpp): textured flat
// faces and faceted cylinders.

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "multimesh/data/mesh.h"

namespace mm::synth {

/// A rectangle of a face, in the face's (u, v) metres, painted with a high-contrast pattern.
struct Poster {
  double u0, v0, u1, v1;
  Eigen::Vector3d rgb;
};

/// Adds the parallelogram origin + s * du + t * dv (s, t in [0, 1]) as a grid of flat cells, each
/// with its own four vertices so colours change sharply at cell borders (edges for features).
/// Counter-clockwise seen from the side du x dv points to. `face` seeds the cells' brightness.
void add_face(TriangleMesh& mesh, const Eigen::Vector3d& origin, const Eigen::Vector3d& du,
              const Eigen::Vector3d& dv, const Eigen::Vector3d& base, double cell_m,
              std::uint64_t seed, std::uint64_t face, const std::vector<Poster>& posters = {});

/// A vertical open cylinder from `base_centre` up by `height`, seen from outside: `segments` flat
/// facets of alternating brightness, one face id each (taken from `face`, which advances).
void add_cylinder(TriangleMesh& mesh, const Eigen::Vector3d& base_centre, double radius,
                  double height, int segments, const Eigen::Vector3d& base, double cell_m,
                  std::uint64_t seed, std::uint64_t& face);

}  // namespace mm::synth
