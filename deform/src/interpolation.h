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

  /// Eq. 12 on every vertex of `mesh` (in parallel over vertices, in the current TBB arena).
  /// Normals turn with the weighted sum of the node rotations, renormalised.
  void deform_in_place(TriangleMesh& mesh) const;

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
