#include "graph_checks.h"

#include <spdlog/spdlog.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <numeric>
#include <string>

#include "multimesh/data/error.h"

namespace mm::pgo {
namespace {

std::string edge_name(std::size_t e, const PoseGraphEdge& edge) {
  return "pose graph edge " + std::to_string(e) + " (" + key_name(edge.from) + " -> " +
         key_name(edge.to) + ")";
}

bool positive_definite(const Eigen::MatrixXd& m) {
  if (!m.allFinite() || !m.isApprox(m.transpose(), 1e-9)) return false;
  const Eigen::LLT<Eigen::MatrixXd> llt(m);
  return llt.info() == Eigen::Success;
}

int find_root(std::vector<int>& parent, int v) {
  while (parent[v] != v) {
    parent[v] = parent[parent[v]];
    v = parent[v];
  }
  return v;
}

}  // namespace

std::string key_name(Key key) {
  const char robot = key_robot(key);
  if (robot == 0) return std::to_string(key_index(key));
  if (robot >= 33 && robot < 127) return std::string(1, robot) + std::to_string(key_index(key));
  return std::to_string(key);
}

GraphIndex index_and_check(const PoseGraph& graph) {
  GraphIndex index;
  index.keys.reserve(graph.vertices.size());
  for (const auto& [key, pose] : graph.vertices) {
    if (!pose.matrix().allFinite()) {
      throw InputError("pose graph vertex " + key_name(key) + " has non-finite values");
    }
    index.index_of[key] = static_cast<int>(index.keys.size());
    index.keys.push_back(key);
  }
  index.edge_vertices.reserve(graph.edges.size());
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    const PoseGraphEdge& edge = graph.edges[e];
    const auto from = index.index_of.find(edge.from);
    const auto to = index.index_of.find(edge.to);
    if (from == index.index_of.end() || to == index.index_of.end()) {
      throw InputError(edge_name(e, edge) + " refers to a vertex the graph does not have");
    }
    if (from->second == to->second) throw InputError(edge_name(e, edge) + " is a self-loop");
    if (!edge.measurement.matrix().allFinite()) {
      throw InputError(edge_name(e, edge) + " has a non-finite measurement");
    }
    // The chordal cost uses only the translation and rotation blocks (their SE-Sync weights), so
    // those must be positive definite. The whole 6x6 matrix is not required to be: the published
    // cubicle graph has cross terms that make it indefinite, and SE-Sync reads it the same way.
    if (!positive_definite(edge.information.topLeftCorner<3, 3>())) {
      throw InputError(edge_name(e, edge) +
                       ": the translation block of its information matrix is not symmetric "
                       "positive definite");
    }
    if (!positive_definite(edge.information.bottomRightCorner<3, 3>())) {
      throw InputError(edge_name(e, edge) +
                       ": the rotation block of its information matrix is not symmetric positive "
                       "definite");
    }
    if (!positive_definite(edge.information)) ++index.indefinite_information;
    index.edge_vertices.emplace_back(from->second, to->second);
  }
  if (index.indefinite_information > 0) {
    spdlog::warn(
        "pose graph: {} edges have a 6x6 information matrix that is not positive definite (its "
        "translation and rotation blocks are, and only those are used)",
        index.indefinite_information);
  }
  return index;
}

std::vector<EdgeWeights> all_edge_weights(const PoseGraph& graph) {
  std::vector<EdgeWeights> weights;
  weights.reserve(graph.edges.size());
  for (const PoseGraphEdge& edge : graph.edges) {
    weights.push_back(edge_weights_from_information(edge.information));
  }
  return weights;
}

std::vector<int> connected_components(const GraphIndex& index, const std::vector<double>& weights,
                                      int* count) {
  const int n = static_cast<int>(index.keys.size());
  std::vector<int> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  for (std::size_t e = 0; e < index.edge_vertices.size(); ++e) {
    if (!weights.empty() && !(weights[e] > 0)) continue;
    const int a = find_root(parent, index.edge_vertices[e].first);
    const int b = find_root(parent, index.edge_vertices[e].second);
    // The smaller vertex index becomes the root, so a component's root is its first vertex.
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  }
  std::vector<int> component(n, -1);
  std::vector<int> id_of_root(n, -1);
  int next = 0;
  for (int v = 0; v < n; ++v) {
    const int root = find_root(parent, v);
    if (id_of_root[root] < 0) id_of_root[root] = next++;
    component[v] = id_of_root[root];
  }
  if (count != nullptr) *count = next;
  return component;
}

}  // namespace mm::pgo
