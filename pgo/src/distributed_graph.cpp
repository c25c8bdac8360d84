// A pose graph spread over ranks: who holds what, and the messages that keep the copies of other
// ranks' vertices current.

#include "distributed_graph.h"

#include <algorithm>
#include <numeric>
#include <set>

#include "graph_checks.h"
#include "multimesh/data/error.h"

namespace mm::pgo {
namespace {

std::string file_name(const std::vector<std::string>& names, const G2oOrigin& origin) {
  return origin.file < names.size() ? names[origin.file]
                                    : "g2o file #" + std::to_string(origin.file + 1);
}

std::string robot_name(char robot) {
  if (robot >= 33 && robot < 127) return std::string(1, robot);
  return std::to_string(static_cast<int>(static_cast<unsigned char>(robot)));
}

// Throws on every rank alike when any rank found an error.
void agree(Exchange& exchange, const std::string& error) {
  const std::string first = exchange.first_error(error);
  if (!first.empty()) throw InputError(first);
}

std::map<char, int> robot_ranks(const PoseGraphShare& share, Exchange& exchange) {
  std::string mine;
  for (const auto& [key, pose] : share.vertices) {
    if (mine.empty() || mine.back() != key_robot(key)) mine.push_back(key_robot(key));
  }
  const std::vector<std::string> all = exchange.all_gather(mine);
  std::map<char, int> owner;
  std::string error;
  for (int r = 0; r < exchange.size(); ++r) {
    for (char robot : all[r]) {
      const auto [it, inserted] = owner.emplace(robot, r);
      if (!inserted && error.empty()) {
        error = "robot " + robot_name(robot) + "'s vertices are in the files of ranks " +
                std::to_string(it->second) + " and " + std::to_string(r) +
                ": give each robot's vertices in files of one rank";
      }
    }
  }
  agree(exchange, error);
  return owner;
}

Key root_of(std::map<Key, Key>& parent, Key k) {
  while (parent.at(k) != k) {
    parent[k] = parent.at(parent.at(k));
    k = parent[k];
  }
  return k;
}

void unite(std::map<Key, Key>& parent, Key a, Key b) {
  a = root_of(parent, a);
  b = root_of(parent, b);
  if (a != b) parent[std::max(a, b)] = std::min(a, b);  // the lower key is the root
}

}  // namespace

bool LocalGraph::owns(Key key) const {
  const auto it = robot_rank.find(key_robot(key));
  return it != robot_rank.end() && it->second == rank;
}

void put_pose(MessageWriter& w, const Pose& pose) { w.put_array(pose.matrix().data(), 16); }

Pose get_pose(MessageReader& r) {
  Pose pose;
  r.get_array(pose.matrix().data(), 16);
  return pose;
}

void put_edge(MessageWriter& w, const PoseGraphEdge& edge, const G2oOrigin& origin) {
  w.put(edge.from);
  w.put(edge.to);
  put_pose(w, edge.measurement);
  w.put_array(edge.information.data(), 36);
  w.put(static_cast<int>(edge.kind));
  w.put(static_cast<std::uint64_t>(origin.file));
  w.put(static_cast<std::uint64_t>(origin.line));
}

PoseGraphEdge get_edge(MessageReader& r, G2oOrigin& origin) {
  PoseGraphEdge edge;
  edge.from = r.get<Key>();
  edge.to = r.get<Key>();
  edge.measurement = get_pose(r);
  r.get_array(edge.information.data(), 36);
  edge.kind = static_cast<EdgeKind>(r.get<int>());
  origin.file = r.get<std::uint64_t>();
  origin.line = r.get<std::uint64_t>();
  return edge;
}

LocalGraph distribute_graph(PoseGraphShare share, Exchange& exchange,
                            const std::vector<std::string>& file_names) {
  LocalGraph local;
  local.rank = exchange.rank();
  local.robot_rank = robot_ranks(share, exchange);
  const int ranks = exchange.size();

  // Each edge goes to every rank holding one of its vertices; this rank keeps those touching its
  // own.
  std::vector<MessageWriter> outgoing(ranks);
  PoseGraphShare mine;
  mine.vertices = std::move(share.vertices);
  std::string error;
  for (std::size_t e = 0; e < share.edges.size(); ++e) {
    const PoseGraphEdge& edge = share.edges[e];
    std::set<int> holders;
    for (Key key : {edge.from, edge.to}) {
      const auto it = local.robot_rank.find(key_robot(key));
      if (it == local.robot_rank.end()) {
        if (error.empty()) {
          error = file_name(file_names, share.origins[e]) + ":" +
                  std::to_string(share.origins[e].line) + ": edge to vertex " +
                  std::to_string(key) + ", which no file defines";
        }
        continue;
      }
      holders.insert(it->second);
    }
    for (int r : holders) {
      if (r == local.rank) {
        mine.edges.push_back(edge);
        mine.origins.push_back(share.origins[e]);
      } else {
        put_edge(outgoing[r], edge, share.origins[e]);
      }
    }
  }
  agree(exchange, error);
  std::vector<std::string> to_rank(ranks);
  for (int r = 0; r < ranks; ++r) to_rank[r] = outgoing[r].take();
  for (const std::string& bytes : exchange.all_to_all(to_rank)) {
    MessageReader reader(bytes);
    while (!reader.at_end()) {
      G2oOrigin origin;
      mine.edges.push_back(get_edge(reader, origin));
      mine.origins.push_back(origin);
    }
  }
  mine = merge_edge_copies(std::move(mine));

  local.graph.vertices = std::move(mine.vertices);
  local.graph.edges = std::move(mine.edges);
  local.origins = std::move(mine.origins);
  std::set<Key> boundary;
  for (const PoseGraphEdge& edge : local.graph.edges) {
    local.counted.push_back(local.owns(edge.from));
    for (Key key : {edge.from, edge.to}) {
      if (!local.owns(key)) boundary.insert(key);
    }
  }

  // Ask each rank for the vertices this one needs copies of; it checks that it has them.
  local.receive_keys.assign(ranks, {});
  for (Key key : boundary) local.receive_keys[local.robot_rank.at(key_robot(key))].push_back(key);
  for (int r = 0; r < ranks; ++r) {
    MessageWriter w;
    w.put_array(local.receive_keys[r].data(), local.receive_keys[r].size());
    to_rank[r] = w.take();
  }
  const std::vector<std::string> requests = exchange.all_to_all(to_rank);
  local.send_keys.assign(ranks, {});
  for (int r = 0; r < ranks; ++r) {
    local.send_keys[r].resize(requests[r].size() / sizeof(Key));
    MessageReader reader(requests[r]);
    reader.get_array(local.send_keys[r].data(), local.send_keys[r].size());
    for (Key key : local.send_keys[r]) {
      if (local.graph.vertices.count(key) == 0 && error.empty()) {
        error = "an edge names vertex " + std::to_string(key) + " of robot " +
                robot_name(key_robot(key)) + ", which no file defines";
      }
    }
  }
  agree(exchange, error);
  for (Key key : boundary) local.graph.vertices[key] = Pose::Identity();
  exchange_boundary(local, exchange);
  return local;
}

void exchange_boundary(LocalGraph& local, Exchange& exchange) {
  const int ranks = exchange.size();
  std::vector<std::string> to_rank(ranks);
  for (int r = 0; r < ranks; ++r) {
    MessageWriter w;
    for (Key key : local.send_keys[r]) put_pose(w, local.graph.vertices.at(key));
    to_rank[r] = w.take();
  }
  const std::vector<std::string> received = exchange.all_to_all(to_rank);
  for (int r = 0; r < ranks; ++r) {
    MessageReader reader(received[r]);
    for (Key key : local.receive_keys[r]) local.graph.vertices.at(key) = get_pose(reader);
  }
}

// Components within the rank first (each named by its lowest key), then joined over the edges
// between ranks on every rank alike from what all of them report.
std::vector<Key> component_anchors(const LocalGraph& local, Exchange& exchange,
                                   const std::vector<double>& weights, int* components) {
  const auto used = [&](std::size_t e) { return weights.empty() || weights[e] > 0; };
  std::map<Key, Key> parent;
  for (const auto& [key, pose] : local.graph.vertices) {
    if (local.owns(key)) parent[key] = key;
  }
  for (std::size_t e = 0; e < local.graph.edges.size(); ++e) {
    const PoseGraphEdge& edge = local.graph.edges[e];
    if (used(e) && local.owns(edge.from) && local.owns(edge.to)) unite(parent, edge.from, edge.to);
  }
  // Message: own component names; (own component, other rank's vertex) per crossing edge; and
  // the component of each own vertex that other ranks hold copies of.
  MessageWriter w;
  std::vector<Key> names;
  for (const auto& [key, up] : parent) {
    if (root_of(parent, key) == key) names.push_back(key);
  }
  w.put_vector(names);
  std::vector<Key> crossings;
  for (std::size_t e = 0; e < local.graph.edges.size(); ++e) {
    const PoseGraphEdge& edge = local.graph.edges[e];
    if (!used(e) || local.owns(edge.from) == local.owns(edge.to)) continue;
    const Key own = local.owns(edge.from) ? edge.from : edge.to;
    crossings.push_back(root_of(parent, own));
    crossings.push_back(local.owns(edge.from) ? edge.to : edge.from);
  }
  w.put_vector(crossings);
  std::set<Key> served;
  for (const std::vector<Key>& keys : local.send_keys) served.insert(keys.begin(), keys.end());
  for (Key key : served) {
    w.put(key);
    w.put(root_of(parent, key));
  }
  std::map<Key, Key> global;
  std::map<Key, Key> component_of_copy;
  std::vector<Key> all_crossings;
  for (const std::string& bytes : exchange.all_gather(w.take())) {
    MessageReader r(bytes);
    for (Key k : r.get_vector<std::vector<Key>>()) global[k] = k;
    const auto pairs = r.get_vector<std::vector<Key>>();
    all_crossings.insert(all_crossings.end(), pairs.begin(), pairs.end());
    while (!r.at_end()) {
      const Key key = r.get<Key>();
      component_of_copy[key] = r.get<Key>();
    }
  }
  for (std::size_t k = 0; k + 1 < all_crossings.size(); k += 2) {
    unite(global, all_crossings[k], component_of_copy.at(all_crossings[k + 1]));
  }
  std::vector<Key> anchors;
  for (const auto& [key, up] : global) {
    if (root_of(global, key) == key) anchors.push_back(key);
  }
  if (components != nullptr) *components = static_cast<int>(anchors.size());
  return anchors;
}

std::vector<int> rank_colours(const LocalGraph& local, Exchange& exchange) {
  MessageWriter w;
  for (int r = 0; r < exchange.size(); ++r) {
    if (!local.send_keys[r].empty() || !local.receive_keys[r].empty()) w.put(r);
  }
  const std::vector<std::string> neighbours = exchange.all_gather(w.take());
  std::vector<int> colour(exchange.size(), -1);
  for (int r = 0; r < exchange.size(); ++r) {
    std::set<int> taken;
    MessageReader reader(neighbours[r]);
    while (!reader.at_end()) {
      const int n = reader.get<int>();
      if (colour[n] >= 0) taken.insert(colour[n]);
    }
    colour[r] = 0;
    while (taken.count(colour[r]) > 0) ++colour[r];
  }
  return colour;
}

double sum_over_ranks(double value, Exchange& exchange) {
  MessageWriter w;
  w.put(value);
  double sum = 0;
  for (const std::string& bytes : exchange.all_gather(w.take())) {
    MessageReader r(bytes);
    sum += r.get<double>();
  }
  return sum;
}

double max_over_ranks(double value, Exchange& exchange) {
  MessageWriter w;
  w.put(value);
  double m = value;
  for (const std::string& bytes : exchange.all_gather(w.take())) {
    MessageReader r(bytes);
    m = std::max(m, r.get<double>());
  }
  return m;
}

}  // namespace mm::pgo
