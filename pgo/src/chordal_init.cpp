// Chordal initialisation: the rotation-averaging relaxation that lets a local solver reach the
// global optimum of the seed's cost (section 3.1 (2)) on the SE-Sync benchmarks.

#include "multimesh/pgo/chordal_init.h"

#include <spdlog/spdlog.h>

#include <Eigen/IterativeLinearSolvers>
#include <Eigen/SparseCholesky>
#include <deque>

#include "chordal_relaxation.h"
#include "graph_checks.h"
#include "multimesh/data/error.h"
#include "multimesh/data/pose.h"
#include "relaxation_systems.h"

namespace mm::pgo {
namespace {

// The first vertex of each connected component over the edges with weight > 0.
std::vector<int> component_anchors(const GraphIndex& index, const std::vector<double>& weights) {
  int components = 0;
  const std::vector<int> component = connected_components(index, weights, &components);
  std::vector<int> anchors;
  for (std::size_t v = 0; v < component.size(); ++v) {
    if (component[v] == static_cast<int>(anchors.size())) anchors.push_back(static_cast<int>(v));
  }
  return anchors;
}

std::vector<Eigen::Matrix3d> rotations_from_rows(const Eigen::MatrixXd& x, const Unknowns& u,
                                                 const std::vector<Pose>& input) {
  std::vector<Eigen::Matrix3d> rotations(input.size());
  for (std::size_t v = 0; v < input.size(); ++v) {
    const int k = u.of_vertex[v];
    rotations[v] = k >= 0 ? project_to_so3(x.middleRows<3>(3 * k).transpose())
                          : Eigen::Matrix3d(input[v].linear());
  }
  return rotations;
}

std::vector<Pose> assemble_poses(const std::vector<Eigen::Matrix3d>& rotations,
                                 const Eigen::MatrixXd& translations, const Unknowns& u,
                                 const std::vector<Pose>& input) {
  std::vector<Pose> out(input.size(), Pose::Identity());
  for (std::size_t v = 0; v < input.size(); ++v) {
    const int k = u.of_vertex[v];
    out[v].linear() = rotations[v];
    out[v].translation() =
        k >= 0 ? Eigen::Vector3d(translations.row(k).transpose()) : input[v].translation();
  }
  return out;
}

}  // namespace

ChordalRelaxation::ChordalRelaxation(const PoseGraph& graph, const GraphIndex& index,
                                     const std::vector<EdgeWeights>& weights)
    : edge_vertices_(index.edge_vertices), weights_(weights) {
  measurements_.reserve(graph.edges.size());
  for (const PoseGraphEdge& edge : graph.edges) measurements_.push_back(edge.measurement);
  input_.reserve(index.keys.size());
  for (Key key : index.keys) {
    input_.push_back(graph.vertices.at(key));
    previous_rotations_.push_back(input_.back().linear().transpose());
    previous_translations_.push_back(input_.back().translation());
  }
}

std::vector<Pose> ChordalRelaxation::solve_direct(const std::vector<double>& edge_weights) const {
  GraphIndex index;
  index.keys.resize(input_.size());
  index.edge_vertices = edge_vertices_;
  const Unknowns u = number_unknowns(input_.size(), component_anchors(index, edge_weights));
  const RelaxationInput in{edge_vertices_, weights_, measurements_, input_, edge_weights};
  Eigen::MatrixXd x;
  if (u.count > 0) x = solve_direct_system(rotation_system(in, u), "rotation");
  const std::vector<Eigen::Matrix3d> rotations = rotations_from_rows(x, u, input_);
  Eigen::MatrixXd t;
  if (u.count > 0) t = solve_direct_system(translation_system(in, u, rotations), "translation");
  return assemble_poses(rotations, t, u, input_);
}

std::vector<Pose> ChordalRelaxation::solve_iterative(const std::vector<double>& edge_weights,
                                                     const std::vector<int>& anchors) {
  const Unknowns u = number_unknowns(input_.size(), anchors);
  if (u.count == 0) return input_;
  const RelaxationInput in{edge_vertices_, weights_, measurements_, input_, edge_weights};
  Eigen::MatrixXd x_previous(3 * u.count, 3), t_previous(u.count, 3);
  for (std::size_t v = 0; v < input_.size(); ++v) {
    const int k = u.of_vertex[v];
    if (k < 0) continue;
    x_previous.middleRows<3>(3 * k) = previous_rotations_[v];
    t_previous.row(k) = previous_translations_[v].transpose();
  }
  const Eigen::MatrixXd x = solve_iterative_system(rotation_system(in, u), x_previous, "rotation");
  const std::vector<Eigen::Matrix3d> rotations = rotations_from_rows(x, u, input_);
  const Eigen::MatrixXd t =
      solve_iterative_system(translation_system(in, u, rotations), t_previous, "translation");
  for (std::size_t v = 0; v < input_.size(); ++v) {
    const int k = u.of_vertex[v];
    if (k < 0) continue;
    previous_rotations_[v] = x.middleRows<3>(3 * k);
    previous_translations_[v] = t.row(k).transpose();
  }
  return assemble_poses(rotations, t, u, input_);
}

std::map<Key, Pose> chordal_initialization(const PoseGraph& graph,
                                           const std::vector<double>& edge_weights) {
  const GraphIndex index = index_and_check(graph);
  const ChordalRelaxation relaxation(graph, index, all_edge_weights(graph));
  const std::vector<Pose> poses = relaxation.solve_direct(edge_weights);
  std::map<Key, Pose> out;
  for (std::size_t v = 0; v < poses.size(); ++v)
    out.emplace_hint(out.end(), index.keys[v], poses[v]);
  return out;
}

std::map<Key, Pose> odometry_initialization(const PoseGraph& graph) {
  const GraphIndex index = index_and_check(graph);
  const int n = static_cast<int>(index.keys.size());
  // Adjacency over odometry edges only, in both directions.
  std::vector<std::vector<std::pair<int, Pose>>> next(n);
  for (std::size_t e = 0; e < graph.edges.size(); ++e) {
    if (graph.edges[e].kind != EdgeKind::kOdometry) continue;
    const auto [i, j] = index.edge_vertices[e];
    next[i].emplace_back(j, graph.edges[e].measurement);
    next[j].emplace_back(i, graph.edges[e].measurement.inverse());
  }
  std::vector<Pose> pose(n);
  std::vector<bool> reached(n, false);
  for (int root = 0; root < n; ++root) {
    if (reached[root]) continue;
    pose[root] = graph.vertices.at(index.keys[root]);
    reached[root] = true;
    std::deque<int> queue{root};
    while (!queue.empty()) {
      const int v = queue.front();
      queue.pop_front();
      for (const auto& [w, relative] : next[v]) {
        if (reached[w]) continue;
        reached[w] = true;
        pose[w] = pose[v] * relative;
        queue.push_back(w);
      }
    }
  }
  std::map<Key, Pose> out;
  for (int v = 0; v < n; ++v) out.emplace_hint(out.end(), index.keys[v], pose[v]);
  return out;
}

}  // namespace mm::pgo
