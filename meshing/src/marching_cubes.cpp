// Marching cubes over the OpenVDB leaves of a TSDF volume (marching_cubes.h).
//
// A cube has its lowest corner at a voxel of some leaf L; that leaf "owns" the cube and the three
// edges leaving that voxel in +x, +y, +z. Pass 1 (parallel, one task per leaf): gather L's voxels
// and the faces of its +x/+y/+z neighbours into a 9^3 block, put a vertex on every owned edge that
// crosses zero between two valid voxels, and emit the cubes' triangles as references (neighbour
// slot, edge key). Pass 2: a prefix sum over the leaves' vertex counts in leaf order gives each
// vertex its global index; pass 3 (parallel) resolves the references. Leaves are visited in the
// tree's sorted order, so the mesh does not depend on the thread count. Unreferenced vertices (on
// crossed edges whose cubes were all dropped for low weight) are removed in order at the end.

#include "multimesh/meshing/marching_cubes.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cassert>
#include <cmath>
#include <cstring>
#include <unordered_map>
#include <vector>

#include "mc_tables.h"
#include "multimesh/tsdf/vdb_grids.h"

namespace mm::meshing {
namespace {

using FloatLeaf = openvdb::FloatGrid::TreeType::LeafNodeType;
using ColorLeaf = openvdb::Vec3fGrid::TreeType::LeafNodeType;
using openvdb::Index;
constexpr int kDim = 8;
constexpr int kPad = kDim + 1;
constexpr int kEdgeKeys = kDim * kDim * kDim * 3;  // (voxel offset, axis)

struct CoordHash {
  std::size_t operator()(const openvdb::Coord& c) const {
    return std::size_t(c.x()) * 73856093u ^ std::size_t(c.y()) * 19349663u ^
           std::size_t(c.z()) * 83492791u;
  }
};

struct LeafRefs {
  const FloatLeaf* distance;
  const FloatLeaf* weight;
  const ColorLeaf* color;
};

/// Which owned edges of a leaf carry a vertex, with rank queries: the vertex of edge `key` is the
/// rank(key)-th vertex of the leaf.
struct EdgeSet {
  std::array<std::uint64_t, kEdgeKeys / 64> bits{};
  std::array<std::uint32_t, kEdgeKeys / 64> before{};
  void set(int key) { bits[key >> 6] |= std::uint64_t(1) << (key & 63); }
  void finish() {
    std::uint32_t n = 0;
    for (std::size_t w = 0; w < bits.size(); ++w) {
      before[w] = n;
      n += std::uint32_t(__builtin_popcountll(bits[w]));
    }
  }
  bool has(int key) const { return (bits[key >> 6] >> (key & 63)) & 1; }
  std::uint32_t rank(int key) const {
    const std::uint64_t below = bits[key >> 6] & ((std::uint64_t(1) << (key & 63)) - 1);
    return before[key >> 6] + std::uint32_t(__builtin_popcountll(below));
  }
};

struct LeafOutput {
  std::array<std::int32_t, 8>
      neighbour{};  ///< leaf index by slot (bit 0: +x, 1: +y, 2: +z); -1 none
  EdgeSet edges;
  std::vector<Eigen::Vector3f> positions;
  std::vector<Rgb8> colors;
  std::vector<std::uint32_t> refs;  ///< 3 per triangle: slot << 16 | edge key
  std::size_t first_vertex = 0;
};

/// The leaf's distances plus one layer from its +x, +y, +z neighbours, and per row along z a bit
/// mask (bit k for voxel k, 9 bits) of the valid voxels and of those inside (distance < 0): the
/// crossed edges and the mixed cubes of a whole row come from a few bit operations.
struct PaddedBlock {
  float distance[kPad][kPad][kPad];
  std::uint16_t valid[kPad][kPad];
  std::uint16_t inside[kPad][kPad];
};

/// Copies the part of neighbour `slot` (bit 0: +x, 1: +y, 2: +z) that the padded block holds:
/// the whole leaf for slot 0, its low face / edge / corner for the others.
void gather_slot(const LeafRefs& leaf, int slot, float min_weight, PaddedBlock& block) {
  const int sx = slot & 1, sy = (slot >> 1) & 1, sz = (slot >> 2) & 1;
  const int nx = sx ? 1 : kDim, ny = sy ? 1 : kDim, nz = sz ? 1 : kDim;
  const float* dist = leaf.distance->buffer().data();
  const float* weight = leaf.weight->buffer().data();
  const auto& mask = leaf.weight->getValueMask();
  for (int i = 0; i < nx; ++i) {
    const std::uint64_t word = mask.template getWord<std::uint64_t>(Index(i));
    for (int j = 0; j < ny; ++j) {
      const int n0 = (i << 6) | (j << 3);
      const int pi = i + sx * kDim, pj = j + sy * kDim;
      const std::uint32_t active = std::uint32_t(word >> (8 * j)) & 0xFFu;
      std::uint32_t valid = 0, inside = 0;
      for (int k = 0; k < nz; ++k) {
        const float w = weight[n0 | k], d = dist[n0 | k];
        block.distance[pi][pj][k + sz * kDim] = d;
        valid |= std::uint32_t((active >> k & 1) && w > 0.0f && w >= min_weight) << k;
        inside |= std::uint32_t(d < 0) << k;
      }
      const int shift = sz * kDim;
      block.valid[pi][pj] |= std::uint16_t(valid << shift);
      block.inside[pi][pj] |= std::uint16_t((inside & valid) << shift);
    }
  }
}

void gather(const std::vector<LeafRefs>& leaves, const LeafOutput& out, float min_weight,
            PaddedBlock& block) {
  std::memset(block.valid, 0, sizeof block.valid);
  std::memset(block.inside, 0, sizeof block.inside);
  for (int slot = 0; slot < 8; ++slot) {
    if (out.neighbour[slot] >= 0) gather_slot(leaves[out.neighbour[slot]], slot, min_weight, block);
  }
}

Rgb8 to_rgb8(const openvdb::Vec3f& c) {
  Rgb8 out;
  for (int a = 0; a < 3; ++a) out[a] = std::uint8_t(std::clamp(std::lround(c[a]), 0L, 255L));
  return out;
}

/// The colour of padded-block voxel (i, j, k), read from the leaf that holds it.
const openvdb::Vec3f& color_at(const std::vector<LeafRefs>& leaves, const LeafOutput& out, int i,
                               int j, int k) {
  const int slot = (i >> 3) | ((j >> 3) << 1) | ((k >> 3) << 2);
  const LeafRefs& leaf = leaves[out.neighbour[slot]];
  return leaf.color->buffer().data()[((i & 7) << 6) | ((j & 7) << 3) | (k & 7)];
}

/// Vertices on the crossed owned edges of the leaf, in key order (voxel offset, then axis).
void leaf_vertices(const std::vector<LeafRefs>& leaves, const PaddedBlock& block,
                   const Eigen::Vector3f& origin_world, bool with_color, float voxel_size,
                   LeafOutput& out) {
  for (int i = 0; i < kDim; ++i) {
    for (int j = 0; j < kDim; ++j) {
      const std::uint32_t v = block.valid[i][j], n = block.inside[i][j];
      // Per axis: both ends valid and of opposite signs.
      const std::uint32_t crossed[3] = {v & block.valid[i + 1][j] & (n ^ block.inside[i + 1][j]),
                                        v & block.valid[i][j + 1] & (n ^ block.inside[i][j + 1]),
                                        v & (v >> 1) & (n ^ (n >> 1))};
      std::uint32_t any = (crossed[0] | crossed[1] | crossed[2]) & 0xFFu;
      while (any) {
        const int k = __builtin_ctz(any);
        any &= any - 1;
        for (int axis = 0; axis < 3; ++axis) {
          if (!(crossed[axis] >> k & 1)) continue;
          const int i1 = i + (axis == 0), j1 = j + (axis == 1), k1 = k + (axis == 2);
          const float d0 = block.distance[i][j][k], d1 = block.distance[i1][j1][k1];
          const float t = d0 / (d0 - d1);  // linear interpolation of the zero crossing
          Eigen::Vector3f p{float(i), float(j), float(k)};
          p[axis] += t;
          out.positions.push_back(origin_world + p * voxel_size);
          if (with_color) {
            const openvdb::Vec3f& c0 = color_at(leaves, out, i, j, k);
            const openvdb::Vec3f& c1 = color_at(leaves, out, i1, j1, k1);
            out.colors.push_back(to_rgb8(c0 + (c1 - c0) * t));
          }
          out.edges.set((((i << 6) | (j << 3) | k) * 3) + axis);
        }
      }
    }
  }
  out.edges.finish();
}

/// Triangles of the cubes whose lowest corner is in the leaf, as (slot, edge key) references.
void leaf_triangles(const PaddedBlock& block, LeafOutput& out) {
  const auto& cases = mc::cases();
  for (int i = 0; i < kDim; ++i) {
    for (int j = 0; j < kDim; ++j) {
      const std::uint32_t v = block.valid[i][j] & block.valid[i + 1][j] & block.valid[i][j + 1] &
                              block.valid[i + 1][j + 1];
      const std::uint32_t n_any = block.inside[i][j] | block.inside[i + 1][j] |
                                  block.inside[i][j + 1] | block.inside[i + 1][j + 1];
      const std::uint32_t n_all = block.inside[i][j] & block.inside[i + 1][j] &
                                  block.inside[i][j + 1] & block.inside[i + 1][j + 1];
      // Cube k: its 8 corners valid, some inside, not all inside.
      std::uint32_t mixed = v & (v >> 1) & (n_any | (n_any >> 1)) & ~(n_all & (n_all >> 1)) & 0xFFu;
      while (mixed) {
        const int k = __builtin_ctz(mixed);
        mixed &= mixed - 1;
        int cube = 0;
        for (int c = 0; c < 8; ++c) {
          const int* o = mc::kCorner[c];
          cube |= int(block.inside[i + o[0]][j + o[1]] >> (k + o[2]) & 1) << c;
        }
        const mc::Case& triangles = cases[cube];
        for (int t = 0; t < triangles.count; ++t) {
          for (int e3 = 0; e3 < 3; ++e3) {
            const int e = triangles.edges[t][e3];
            const int* low = mc::kCorner[mc::kEdgeCorners[e][0]];
            const int* high = mc::kCorner[mc::kEdgeCorners[e][1]];
            const int axis = high[0] != low[0] ? 0 : (high[1] != low[1] ? 1 : 2);
            int g[3] = {i + low[0], j + low[1], k + low[2]};
            int slot = 0;
            for (int a = 0; a < 3; ++a) {
              if (g[a] == kDim) {
                slot |= 1 << a;
                g[a] = 0;
              }
            }
            const int key = (((g[0] << 6) | (g[1] << 3) | g[2]) * 3) + axis;
            out.refs.push_back(std::uint32_t(slot) << 16 | std::uint32_t(key));
          }
        }
      }
    }
  }
}

void mesh_leaf(const std::vector<LeafRefs>& leaves, std::size_t index, LeafOutput& out,
               const MeshingOptions& options, bool with_color, float voxel_size) {
  PaddedBlock block;
  gather(leaves, out, options.min_weight, block);
  const openvdb::Coord origin = leaves[index].weight->origin();
  const Eigen::Vector3f origin_world =
      Eigen::Vector3f(float(origin.x()), float(origin.y()), float(origin.z())) * voxel_size;
  leaf_vertices(leaves, block, origin_world, with_color, voxel_size, out);
  leaf_triangles(block, out);
}

void add_vertex_normals(TriangleMesh& mesh) {
  // Area-weighted: the cross product's length is twice the area. Summed in triangle order.
  mesh.normals.assign(mesh.vertices.size(), Eigen::Vector3f::Zero());
  for (const Eigen::Vector3i& f : mesh.triangles) {
    const Eigen::Vector3f n = (mesh.vertices[f[1]] - mesh.vertices[f[0]])
                                  .cross(mesh.vertices[f[2]] - mesh.vertices[f[0]]);
    for (int c = 0; c < 3; ++c) mesh.normals[f[c]] += n;
  }
  tbb::parallel_for(
      tbb::blocked_range<std::size_t>(0, mesh.normals.size(), 4096), [&](const auto& r) {
        for (std::size_t v = r.begin(); v < r.end(); ++v) {
          const float len = mesh.normals[v].norm();
          mesh.normals[v] =
              len > 0 ? Eigen::Vector3f(mesh.normals[v] / len) : Eigen::Vector3f::UnitZ();
        }
      });
}

}  // namespace

TriangleMesh extract_mesh(const tsdf::TsdfVolume& volume, const MeshingOptions& options) {
  const tsdf::TsdfVolume::Grids& grids = volume.grids();
  const bool with_color = options.colors && volume.options().integrate_color;
  const float voxel_size = float(volume.options().voxel_size);

  // Leaves in the trees' sorted order (the three trees share one topology).
  std::vector<LeafRefs> leaves;
  leaves.reserve(grids.weight->tree().leafCount());
  {
    auto d = grids.distance->tree().cbeginLeaf();
    auto c = grids.color->tree().cbeginLeaf();
    for (auto w = grids.weight->tree().cbeginLeaf(); w; ++w, ++d, ++c) {
      assert(d && c && d->origin() == w->origin() && c->origin() == w->origin());
      leaves.push_back({d.getLeaf(), w.getLeaf(), c.getLeaf()});
    }
  }
  std::unordered_map<openvdb::Coord, std::int32_t, CoordHash> index_of;
  index_of.reserve(leaves.size() * 2);
  for (std::size_t i = 0; i < leaves.size(); ++i) {
    index_of.emplace(leaves[i].weight->origin(), std::int32_t(i));
  }

  std::vector<LeafOutput> outputs(leaves.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, leaves.size(), 4), [&](const auto& r) {
    for (std::size_t i = r.begin(); i < r.end(); ++i) {
      const openvdb::Coord origin = leaves[i].weight->origin();
      for (int slot = 0; slot < 8; ++slot) {
        const openvdb::Coord o =
            origin +
            openvdb::Coord((slot & 1) * kDim, ((slot >> 1) & 1) * kDim, ((slot >> 2) & 1) * kDim);
        const auto it = index_of.find(o);
        outputs[i].neighbour[slot] = it == index_of.end() ? -1 : it->second;
      }
      mesh_leaf(leaves, i, outputs[i], options, with_color, voxel_size);
    }
  });

  std::size_t vertex_count = 0, triangle_count = 0;
  std::vector<std::size_t> first_triangle(outputs.size());
  for (std::size_t i = 0; i < outputs.size(); ++i) {
    outputs[i].first_vertex = vertex_count;
    first_triangle[i] = triangle_count;
    vertex_count += outputs[i].positions.size();
    triangle_count += outputs[i].refs.size() / 3;
  }

  TriangleMesh mesh;
  mesh.vertices.resize(vertex_count);
  if (with_color) mesh.colors.resize(vertex_count);
  mesh.triangles.resize(triangle_count);
  std::vector<std::uint8_t> used(vertex_count, 0);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, outputs.size(), 16), [&](const auto& r) {
    for (std::size_t i = r.begin(); i < r.end(); ++i) {
      const LeafOutput& out = outputs[i];
      std::copy(out.positions.begin(), out.positions.end(),
                mesh.vertices.begin() + std::ptrdiff_t(out.first_vertex));
      if (with_color) {
        std::copy(out.colors.begin(), out.colors.end(),
                  mesh.colors.begin() + std::ptrdiff_t(out.first_vertex));
      }
      for (std::size_t t = 0; t < out.refs.size() / 3; ++t) {
        Eigen::Vector3i& face = mesh.triangles[first_triangle[i] + t];
        for (int v = 0; v < 3; ++v) {
          const std::uint32_t ref = out.refs[3 * t + v];
          const LeafOutput& owner = outputs[out.neighbour[ref >> 16]];
          const int key = int(ref & 0xFFFF);
          assert(owner.edges.has(key));
          face[v] = int(owner.first_vertex + owner.edges.rank(key));
        }
      }
    }
  });
  // Mark, then compact in order: the surviving vertices keep their relative order.
  for (const Eigen::Vector3i& f : mesh.triangles) used[f[0]] = used[f[1]] = used[f[2]] = 1;
  std::vector<int> new_index(vertex_count, -1);
  std::size_t kept = 0;
  for (std::size_t v = 0; v < vertex_count; ++v) {
    if (!used[v]) continue;
    new_index[v] = int(kept);
    mesh.vertices[kept] = mesh.vertices[v];
    if (with_color) mesh.colors[kept] = mesh.colors[v];
    ++kept;
  }
  mesh.vertices.resize(kept);
  if (with_color) mesh.colors.resize(kept);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, mesh.triangles.size(), 4096),
                    [&](const auto& r) {
                      for (std::size_t t = r.begin(); t < r.end(); ++t) {
                        for (int v = 0; v < 3; ++v) {
                          mesh.triangles[t][v] = new_index[mesh.triangles[t][v]];
                        }
                      }
                    });
  if (options.compute_normals) add_vertex_normals(mesh);
  return mesh;
}

}  // namespace mm::meshing
