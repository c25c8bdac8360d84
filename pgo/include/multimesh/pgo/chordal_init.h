#pragma once
// Starting points for the local solver: chordal relaxation (the default), odometry chaining.

#include <map>
#include <vector>

#include "multimesh/data/pose_graph.h"

namespace mm::pgo {

/// Chordal initialisation (Carlone et al. 2015, as in SE-Sync and dpgo): rotations by linear least
/// squares on sum kappa_e w_e |R_j - R_i R_ij|_F^2 with R unconstrained, each then projected onto
/// SO(3) by SVD; translations by linear least squares on sum tau_e w_e |t_j - t_i - R_i t_ij|^2
/// with the rotations fixed. The first vertex of each connected component (over edges with w_e > 0)
/// keeps its input pose (the gauge). `edge_weights` may be empty (all ones). Exact on noise-free
/// graphs.
std::map<Key, Pose> chordal_initialization(const PoseGraph& graph,
                                           const std::vector<double>& edge_weights = {});

/// Odometry chaining: from the first vertex of each robot (its input pose), compose odometry edges
/// in index order. A vertex no odometry edge reaches keeps its input pose.
std::map<Key, Pose> odometry_initialization(const PoseGraph& graph);

}  // namespace mm::pgo
