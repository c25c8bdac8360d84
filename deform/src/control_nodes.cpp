#include "control_nodes.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "multimesh/data/error.h"

namespace mm::deform {
namespace {

// Cells are packed into one 64-bit key, 21 bits per axis around an offset, so that sorting the
// keys orders the nodes the same way on every run and machine.
constexpr std::int64_t kCellBits = 21;
constexpr std::int64_t kCellOffset = std::int64_t{1} << (kCellBits - 1);

std::uint64_t cell_key(const Eigen::Vector3f& v, double grid, std::size_t vertex_index) {
  std::uint64_t key = 0;
  for (int axis = 0; axis < 3; ++axis) {
    const double c = std::floor(static_cast<double>(v[axis]) / grid);
    if (!std::isfinite(c)) {
      throw InputError("mesh vertex " + std::to_string(vertex_index) + " is not finite");
    }
    if (c < -kCellOffset || c >= kCellOffset) {
      throw InputError("mesh vertex " + std::to_string(vertex_index) +
                       " is too far from the origin for a node grid of " + std::to_string(grid) +
                       " m");
    }
    key =
        (key << kCellBits) | static_cast<std::uint64_t>(static_cast<std::int64_t>(c) + kCellOffset);
  }
  return key;
}

}  // namespace

ControlNodes cluster_vertices(const TriangleMesh& mesh, double grid) {
  const std::size_t n = mesh.vertices.size();
  std::vector<std::uint64_t> keys(n);
  for (std::size_t i = 0; i < n; ++i) keys[i] = cell_key(mesh.vertices[i], grid, i);

  std::vector<std::uint64_t> cells = keys;
  std::sort(cells.begin(), cells.end());
  cells.erase(std::unique(cells.begin(), cells.end()), cells.end());

  ControlNodes nodes;
  nodes.positions.assign(cells.size(), Eigen::Vector3d::Zero());
  std::vector<std::uint32_t> node_of(n);
  std::vector<std::size_t> count(cells.size(), 0);
  for (std::size_t i = 0; i < n; ++i) {
    const auto it = std::lower_bound(cells.begin(), cells.end(), keys[i]);
    const auto node = static_cast<std::uint32_t>(it - cells.begin());
    node_of[i] = node;
    nodes.positions[node] += mesh.vertices[i].cast<double>();
    ++count[node];
  }
  for (std::size_t k = 0; k < cells.size(); ++k) {
    nodes.positions[k] /= static_cast<double>(count[k]);
  }

  for (std::size_t t = 0; t < mesh.triangles.size(); ++t) {
    std::array<std::uint32_t, 3> c{};
    for (int corner = 0; corner < 3; ++corner) {
      const int v = mesh.triangles[t][corner];
      if (v < 0 || static_cast<std::size_t>(v) >= n) {
        throw InputError("mesh triangle " + std::to_string(t) + " indexes vertex " +
                         std::to_string(v) + " of " + std::to_string(n));
      }
      c[corner] = node_of[v];
    }
    for (int e = 0; e < 3; ++e) {
      const std::uint32_t a = c[e];
      const std::uint32_t b = c[(e + 1) % 3];
      if (a != b) nodes.edges.emplace_back(std::min(a, b), std::max(a, b));
    }
    if (c[0] != c[1] && c[1] != c[2] && c[0] != c[2]) {
      std::sort(c.begin(), c.end());
      nodes.triangles.push_back(c);
    }
  }
  std::sort(nodes.edges.begin(), nodes.edges.end());
  nodes.edges.erase(std::unique(nodes.edges.begin(), nodes.edges.end()), nodes.edges.end());
  std::sort(nodes.triangles.begin(), nodes.triangles.end());
  nodes.triangles.erase(std::unique(nodes.triangles.begin(), nodes.triangles.end()),
                        nodes.triangles.end());
  return nodes;
}

}  // namespace mm::deform
