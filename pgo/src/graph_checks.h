#pragma once
// Checks of an input pose graph and its index structure, shared by the solvers.

#include <map>
#include <vector>

#include "multimesh/data/pose_graph.h"
#include "multimesh/pgo/chordal_residual.h"

namespace mm::pgo {

/// Vertex keys in order and, per edge, the indices of its two vertices.
struct GraphIndex {
  std::vector<Key> keys;
  std::map<Key, int> index_of;
  std::vector<std::pair<int, int>> edge_vertices;
  int indefinite_information = 0;  ///< edges whose whole 6x6 information is not positive definite
};

/// Throws InputError naming the edge (by position and keys) on an edge to an unknown vertex, a
/// self-loop, non-finite values, or an information matrix whose translation or rotation block is
/// not symmetric positive definite (the blocks the chordal cost uses); warns when only the whole
/// 6x6 matrix is indefinite.
GraphIndex index_and_check(const PoseGraph& graph);

std::vector<EdgeWeights> all_edge_weights(const PoseGraph& graph);

/// Connected components over edges whose weight is > 0 (weights may be empty: all edges). Returns
/// per vertex its component id (0, 1, ... in order of each component's first vertex).
std::vector<int> connected_components(const GraphIndex& index, const std::vector<double>& weights,
                                      int* count);

/// A human-readable name for a key: "a17" for a robot character, "17" otherwise.
std::string key_name(Key key);

}  // namespace mm::pgo
