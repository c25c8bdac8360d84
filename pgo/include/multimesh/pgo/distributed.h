#pragma once
// The back end over several ranks (processes), each holding the graph of a share of the robots.
// Two modes (docs/backend.md, "Over several processes"):
//  - gather: every rank sends its share to rank 0, which runs the single-process back end
//    (robust_initialize, then optimize_pose_graph) and sends each rank its robots' poses back;
//  - distributed: the robust initialisation runs on rank 0 from the inter-robot closures alone
//    (equations 4-6 need nothing else), then GNC-TLS and the final solve run by block-coordinate
//    descent, each rank minimising over its own robots' poses with the other ranks' poses at the
//    edges between them held fixed, ranks exchanging only those poses.

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "multimesh/data/exchange.h"
#include "multimesh/data/io.h"
#include "multimesh/pgo/optimize.h"
#include "multimesh/pgo/robust_init.h"

namespace mm::pgo {

enum class DistributedMode { kGather, kDistributed };

struct DistributedOptions {
  DistributedMode mode = DistributedMode::kDistributed;
  PgoOptions pgo;  ///< robust, inlier_probability, gnc and the iteration caps
  RobustInitOptions init;
  bool robust_init = true;  ///< multi-robot graphs: robust initialisation first
  /// Distributed mode: the final descent stops when a sweep over the ranks lowers the cost by less
  /// than this, relatively (or after max_sweeps).
  double relative_cost_tolerance = 1e-13;
  int max_sweeps = 5000;
  /// The input files (by the index of PoseGraphShare::origins), to name them in errors.
  std::vector<std::string> file_names;
};

struct DistributedResult {
  /// On rank 0: the whole graph, edges in read_g2o's order, with the optimised vertices and the
  /// figures of the solve. On the other ranks only `graph.vertices` (their own robots).
  PgoResult pgo;
  /// On rank 0, when the robust initialisation ran: its result (its `graph` is left empty).
  bool initialized = false;
  RobustInitResult init;
  int sweeps = 0;       ///< block-coordinate sweeps over the ranks (distributed mode)
  int gnc_sweeps = 0;   ///< of those, the GNC steps
  int colours = 1;      ///< rank groups that update one after the other in a sweep
  int rank_robots = 0;  ///< robots this rank holds
};

/// The files of `rank` among `files` files shared by `ranks` ranks, in the order given: the
/// contiguous block [floor(rank files / ranks), floor((rank + 1) files / ranks)).
std::vector<std::size_t> files_of_rank(std::size_t files, int rank, int ranks);

/// Collective: every rank passes its share (read_g2o_share of files_of_rank). Each robot's vertices
/// must all be in one rank's share. Throws InputError on every rank alike for a bad graph.
DistributedResult optimize_distributed(PoseGraphShare share, Exchange& exchange,
                                       const DistributedOptions& options);

}  // namespace mm::pgo
