#include "multimesh/data/exchange.h"

#include <nlohmann/json.hpp>

namespace mm {

std::vector<std::string> Exchange::all_to_all(const std::vector<std::string>& to_rank) {
  if (static_cast<int>(to_rank.size()) != size()) {
    throw std::logic_error("Exchange::all_to_all: one message per rank is needed");
  }
  std::vector<std::string> received = transport_all_to_all(to_rank);
  Traffic& t = traffic_[stage_];
  for (int r = 0; r < size(); ++r) {
    if (r == rank()) continue;
    t.sent += to_rank[r].size();
    t.received += received[r].size();
  }
  ++t.messages;
  return received;
}

std::vector<std::string> Exchange::all_gather(const std::string& mine) {
  std::vector<std::string> received = transport_all_gather(mine);
  Traffic& t = traffic_[stage_];
  for (int r = 0; r < size(); ++r) {
    if (r == rank()) continue;
    t.sent += mine.size();
    t.received += received[r].size();
  }
  ++t.messages;
  return received;
}

std::string Exchange::broadcast(const std::string& message, int root) {
  std::vector<std::string> out(size());
  if (rank() == root) out.assign(size(), message);
  return all_to_all(out)[root];
}

std::string Exchange::first_error(const std::string& error) {
  for (std::string& e : all_gather(error)) {
    if (!e.empty()) return std::move(e);
  }
  return {};
}

std::string gather_traffic_json(Exchange& exchange) {
  nlohmann::json mine = nlohmann::json::object();
  for (const auto& [stage, t] : exchange.traffic()) {
    mine[stage] = {
        {"bytes_sent", t.sent}, {"bytes_received", t.received}, {"collectives", t.messages}};
  }
  const std::vector<std::string> all = exchange.all_gather(mine.dump());
  nlohmann::json ranks = nlohmann::json::array();
  for (const std::string& text : all) ranks.push_back(nlohmann::json::parse(text));
  return ranks.dump();
}

}  // namespace mm
