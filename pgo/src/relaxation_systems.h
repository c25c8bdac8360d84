#pragma once
// The two linear least-squares systems of the chordal relaxation (Carlone et al. 2015), shared by
// the single-process relaxation (chordal_relaxation.h) and the distributed one, whose blocks hold
// the other ranks' vertices fixed at their current (unprojected) values.

#include <Eigen/Core>
#include <Eigen/SparseCore>
#include <vector>

#include "multimesh/data/pose_graph.h"
#include "multimesh/pgo/chordal_residual.h"

namespace mm::pgo {

/// Unknown numbering: fixed vertices (anchors) keep their values, the others are numbered.
struct Unknowns {
  std::vector<int> of_vertex;  ///< -1 for a fixed vertex
  int count = 0;
};
Unknowns number_unknowns(std::size_t vertices, const std::vector<int>& anchors);

/// A symmetric positive definite system H x = rhs with several right-hand sides.
struct LinearSystem {
  Eigen::SparseMatrix<double> H;
  Eigen::MatrixXd rhs;
};

struct RelaxationInput {
  const std::vector<std::pair<int, int>>& edge_vertices;
  const std::vector<EdgeWeights>& weights;
  const std::vector<Pose>& measurements;
  const std::vector<Pose>& input;           ///< fixed vertices' translations (and rotations)
  const std::vector<double>& edge_weights;  ///< empty: all ones
  /// Fixed vertices' rotation rows (R^T, unprojected); null: their input rotations.
  const std::vector<Eigen::Matrix3d>* rotation_rows = nullptr;

  double weight(std::size_t e) const { return edge_weights.empty() ? 1.0 : edge_weights[e]; }
  Eigen::Matrix3d fixed_rows(int v) const {
    return rotation_rows != nullptr ? (*rotation_rows)[v]
                                    : Eigen::Matrix3d(input[v].linear().transpose());
  }
};

/// Rotations: sum_e kappa_e w_e |R_j - R_i R_ij|_F^2 with R unconstrained; the unknowns of vertex
/// k are the rows 3k..3k+2, holding R^T.
LinearSystem rotation_system(const RelaxationInput& in, const Unknowns& u);
/// Translations given every vertex's rotation: sum_e tau_e w_e |t_j - t_i - R_i t_ij|^2.
LinearSystem translation_system(const RelaxationInput& in, const Unknowns& u,
                                const std::vector<Eigen::Matrix3d>& rotations);

/// Sparse LDLT; throws InputError naming `what` on a singular system.
Eigen::MatrixXd solve_direct_system(const LinearSystem& s, const char* what);
/// Conjugate gradients from `previous` with a proximal term 1e-10 (mean diagonal), which keeps
/// the system definite when zero weights cut part of the graph off every fixed vertex (that part
/// then stays where it was); falls back to the direct solve.
Eigen::MatrixXd solve_iterative_system(LinearSystem s, const Eigen::MatrixXd& previous,
                                       const char* what);

}  // namespace mm::pgo
