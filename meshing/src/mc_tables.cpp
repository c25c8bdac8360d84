// Builds the 256 marching-cubes cases instead of typing them in, from one rule per cube face.
//
// On a face, walk its four edges counter-clockwise as seen from outside the cube. Where the walk
// goes from an outside corner to an inside one it "enters", where it goes back out it "leaves".
// Each stretch of inside corners is cut off by a segment from the edge where it is left back to
// the edge where it was entered; so on a face with two diagonal inside corners the two corners are
// separated (the classic choice). The rule depends only on the face's four corners, so the two
// cubes sharing a face cut it the same way and the surface has no cracks. A crossed edge is entered
// on one of its two faces and left on the other, so the segments chain into closed loops; each loop
// is fanned into triangles. Every loop is wound the same way relative to the inside, which makes
// the orientation consistent across all cases; case 1 fixes which way is "outward".

#include "mc_tables.h"

#include <Eigen/Geometry>
#include <cassert>
#include <vector>

namespace mm::meshing::mc {
namespace {

// The six faces, corners counter-clockwise seen from outside (normal = (c1 - c0) x (c2 - c1)).
constexpr int kFaces[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4},
                              {3, 7, 6, 2}, {0, 4, 7, 3}, {1, 2, 6, 5}};

int edge_between(int a, int b) {
  for (int e = 0; e < 12; ++e) {
    if ((kEdgeCorners[e][0] == a && kEdgeCorners[e][1] == b) ||
        (kEdgeCorners[e][0] == b && kEdgeCorners[e][1] == a)) {
      return e;
    }
  }
  assert(false && "not a cube edge");
  return -1;
}

Eigen::Vector3d edge_midpoint(int e) {
  const int* a = kCorner[kEdgeCorners[e][0]];
  const int* b = kCorner[kEdgeCorners[e][1]];
  return 0.5 * Eigen::Vector3d(a[0] + b[0], a[1] + b[1], a[2] + b[2]);
}

/// Loops of crossed edges for one case, each in chaining order.
std::vector<std::vector<int>> loops_of(int index) {
  auto inside = [index](int corner) { return (index >> corner) & 1; };
  int next[12];
  for (int& n : next) n = -1;
  for (const auto& face : kFaces) {
    int crossing_edge[4];
    bool enters[4];
    int count = 0;
    for (int k = 0; k < 4; ++k) {
      const int a = face[k], b = face[(k + 1) % 4];
      if (inside(a) == inside(b)) continue;
      crossing_edge[count] = edge_between(a, b);
      enters[count] = inside(b);
      ++count;
    }
    // Crossings alternate enter / leave around the face; pair each leave with the enter before it.
    for (int c = 0; c < count; ++c) {
      if (enters[c]) continue;
      const int before = (c + count - 1) % count;
      assert(enters[before]);
      next[crossing_edge[c]] = crossing_edge[before];
    }
  }
  std::vector<std::vector<int>> loops;
  bool used[12] = {};
  for (int start = 0; start < 12; ++start) {
    if (next[start] < 0 || used[start]) continue;
    std::vector<int> loop;
    for (int e = start; !used[e]; e = next[e]) {
      used[e] = true;
      loop.push_back(e);
    }
    loops.push_back(loop);
  }
  return loops;
}

std::array<Case, 256> build_cases() {
  std::array<Case, 256> cases{};
  for (int index = 0; index < 256; ++index) {
    Case& c = cases[index];
    for (const auto& loop : loops_of(index)) {
      for (std::size_t i = 1; i + 1 < loop.size(); ++i) {
        assert(c.count < kMaxTriangles);
        c.edges[c.count][0] = std::uint8_t(loop[0]);
        c.edges[c.count][1] = std::uint8_t(loop[i]);
        c.edges[c.count][2] = std::uint8_t(loop[i + 1]);
        ++c.count;
      }
    }
  }
  // Case 1: only corner 0 (the origin) inside; the outward normal points away from it.
  const Case& one = cases[1];
  const Eigen::Vector3d n =
      (edge_midpoint(one.edges[0][1]) - edge_midpoint(one.edges[0][0]))
          .cross(edge_midpoint(one.edges[0][2]) - edge_midpoint(one.edges[0][0]));
  if (n.dot(Eigen::Vector3d(1, 1, 1)) < 0) {
    for (Case& c : cases) {
      for (int t = 0; t < c.count; ++t) std::swap(c.edges[t][1], c.edges[t][2]);
    }
  }
  return cases;
}

}  // namespace

const std::array<Case, 256>& cases() {
  static const std::array<Case, 256> table = build_cases();
  return table;
}

}  // namespace mm::meshing::mc
