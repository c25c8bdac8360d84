#pragma once
// Marching-cubes case tables in the Lorensen-Cline layout: corner i of a cube is at offset
// kCorner[i]; edge e joins corners kEdgeCorners[e]; case index bit i is set when corner i is inside
// (distance < 0). For each of the 256 cases, the triangles as triples of edge numbers, wound
// counter-clockwise seen from the outside (positive, observed side).

#include <array>
#include <cstdint>

namespace mm::meshing::mc {

constexpr int kCorner[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                               {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
constexpr int kEdgeCorners[12][2] = {{0, 1}, {1, 2}, {3, 2}, {0, 3}, {4, 5}, {5, 6},
                                     {7, 6}, {4, 7}, {0, 4}, {1, 5}, {2, 6}, {3, 7}};

/// Up to kMaxTriangles triangles per case; `count` of them are used.
constexpr int kMaxTriangles = 10;  // at most 12 crossed edges, 2 fewer triangles per loop
struct Case {
  std::uint8_t count = 0;
  std::uint8_t edges[kMaxTriangles][3] = {};
};

/// The 256 cases, built once (see mc_tables.cpp for how).
const std::array<Case, 256>& cases();

}  // namespace mm::meshing::mc
