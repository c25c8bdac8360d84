#pragma once
// One rank's part of a pose graph spread over ranks: its robots' vertices, every edge that touches
// them, and copies of the other ranks' vertices at the ends of those edges (the boundary), which
// exchange_boundary() brings up to date. Internal to mm_pgo (distributed.cpp).

#include <map>
#include <string>
#include <vector>

#include "multimesh/data/exchange.h"
#include "multimesh/data/io.h"

namespace mm::pgo {

struct LocalGraph {
  int rank = 0;
  std::map<char, int> robot_rank;  ///< every robot of the run and the rank that holds it
  PoseGraph graph;                 ///< own and boundary vertices; the edges touching own ones
  std::vector<G2oOrigin> origins;  ///< per edge: where it was read (its place in read_g2o's order)
  /// Per edge: this rank counts it in sums over the whole graph (it holds the edge's first
  /// vertex), so that an edge between two ranks is counted once.
  std::vector<bool> counted;
  std::vector<std::vector<Key>> send_keys;     ///< per rank: own vertices that rank holds copies of
  std::vector<std::vector<Key>> receive_keys;  ///< per rank: its vertices this rank holds copies of

  bool owns(Key key) const;
};

/// Collective. Shares out the edges that cross ranks (each goes to the ranks holding its
/// vertices), merges copies of one edge as read_g2o does, and sets up the boundary. Throws
/// InputError (on every rank alike) when a robot's vertices are in two ranks' shares or an edge
/// names a vertex that no share defines.
LocalGraph distribute_graph(PoseGraphShare share, Exchange& exchange,
                            const std::vector<std::string>& file_names);

/// Collective: every rank's copies of other ranks' vertices take those ranks' current values.
void exchange_boundary(LocalGraph& local, Exchange& exchange);

/// Collective: the first vertex (lowest key) of every connected component of the whole graph over
/// the edges of weight > 0 (`weights` per local edge; empty: every edge), as optimize_pose_graph
/// and chordal_initialization hold them fixed; `components` (may be null) gets their number.
std::vector<Key> component_anchors(const LocalGraph& local, Exchange& exchange,
                                   const std::vector<double>& weights, int* components);

/// Collective: a colour per rank such that two ranks sharing an edge differ (greedy in rank
/// order); ranks of one colour can update their poses at the same time.
std::vector<int> rank_colours(const LocalGraph& local, Exchange& exchange);

/// Sum over ranks of one number each, added in rank order so that every rank gets the same bits.
double sum_over_ranks(double value, Exchange& exchange);
double max_over_ranks(double value, Exchange& exchange);

void put_pose(MessageWriter& w, const Pose& pose);
Pose get_pose(MessageReader& r);
void put_edge(MessageWriter& w, const PoseGraphEdge& edge, const G2oOrigin& origin);
PoseGraphEdge get_edge(MessageReader& r, G2oOrigin& origin);

}  // namespace mm::pgo
