#pragma once
// The chordal relaxation's linear systems (relaxation_systems.h) solved over the ranks by the
// same method solve_iterative_system uses in one process: Jacobi-preconditioned conjugate
// gradients from the previous solution, with its proximal term. Internal to mm_pgo.

#include <Eigen/Core>

#include "distributed_graph.h"
#include "graph_checks.h"
#include "relaxation_systems.h"

namespace mm::pgo {

/// Collective. `system` is built on this rank's local graph with its own and its boundary vertices
/// as unknowns (`u`, `block` unknowns per vertex): its rows of own unknowns are then rows of the
/// whole graph's system, since every edge at an own vertex is local. Each iteration sends the
/// search direction's entries at the boundary (the matrix-vector product needs them) and sums
/// three dot products over the ranks. Returns every local unknown: own ones solved, boundary ones
/// their owners' values. `iterations` (may be null) gets the iterations run.
Eigen::MatrixXd solve_over_ranks(LinearSystem system, const Unknowns& u, int block,
                                 const GraphIndex& index, const LocalGraph& local,
                                 Exchange& exchange, const Eigen::MatrixXd& previous,
                                 int* iterations);

}  // namespace mm::pgo
