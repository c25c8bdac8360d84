#pragma once
// Eq. 12-13: moving every mesh vertex by its nearest control nodes.

#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <vector>

#include "multimesh/data/mesh.h"

namespace mm::deform {

/// A k-d tree (nanoflann) over the control nodes' original positions g_k and the node transforms
/// (R_k, t_k); applies eq. 12 with the weights of eq. 13.
class Interpolator {
 public:
  Interpolator(const std::vector<Eigen::Vector3d>& node_positions,
               const std::vector<Eigen::Vector3d>& node_translations,
               const std::vector<Eigen::Quaterniond>& node_rotations, int k);
  ~Interpolator();
  Interpolator(const Interpolator&) = delete;
  Interpolator& operator=(const Interpolator&) = delete;

  /// Nodes moving `v` and their eq. 13 weights; returns how many (<= k). `nodes` and `weights`
  /// must hold k + 1 entries (the (k+1)-th nearest node is looked up for dmax).
  int weights(const Eigen::Vector3d& v, std::uint32_t* nodes, double* weights) const;

  /// Eq. 12 at one point: v~ = sum_j s_j(v) [R_j (v - g_j) + t_j] over the k nearest nodes, with
  /// the weights s_j(v) = (1 - |v - g_j| / dmax)^2 of eq. 13 normalised to sum 1 (dmax: the
  /// (k+1)-th nearest node's distance). Where `blended_rotation` is given it receives
  /// sum_j s_j(v) R_j, which turns the point's normal.
  Eigen::Vector3d deform_point(const Eigen::Vector3d& v,
                               Eigen::Matrix3d* blended_rotation = nullptr) const;

  /// Eq. 12 on vertices [begin, end) of `mesh` (in parallel, in the current TBB arena; each vertex
  /// on its own, so the result does not depend on the thread count). Normals, if the mesh has
  /// them, turn with the weighted sum of the node rotations, renormalised.
  void deform_in_place(TriangleMesh& mesh, std::size_t begin, std::size_t end) const;

 private:
  struct Tree;
  const std::vector<Eigen::Vector3d>& g_;
  const std::vector<Eigen::Vector3d>& t_;
  std::vector<Eigen::Matrix3d> R_;
  bool has_rotations_ = false;
  int k_;
  std::unique_ptr<Tree> tree_;
};

}  // namespace mm::deform
