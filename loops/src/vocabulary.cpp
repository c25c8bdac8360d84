#include "vocabulary.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <map>

#include "hamming.h"

namespace mm::loops {
namespace {

constexpr int kIterations = 8;  ///< k-majority rounds per node; assignments settle in a few

std::size_t nearest(const std::vector<BinaryDescriptor>& centres, const BinaryDescriptor& d) {
  std::size_t best = 0;
  int best_distance = 257;
  for (std::size_t c = 0; c < centres.size(); ++c) {
    const int distance = hamming(centres[c], d);
    if (distance < best_distance) {
      best_distance = distance;
      best = c;
    }
  }
  return best;
}

/// Each bit of the centre is the majority of its members' bits (the Hamming-space median).
BinaryDescriptor majority(const std::vector<BinaryDescriptor>& sample,
                          const std::vector<std::uint32_t>& members) {
  std::array<std::uint32_t, 256> ones{};
  for (std::uint32_t m : members) {
    for (int bit = 0; bit < 256; ++bit) ones[bit] += (sample[m][bit / 8] >> (bit % 8)) & 1u;
  }
  BinaryDescriptor centre{};
  for (int bit = 0; bit < 256; ++bit) {
    if (2 * ones[bit] > members.size()) centre[bit / 8] |= std::uint8_t(1u << (bit % 8));
  }
  return centre;
}

/// k-majority clustering of `members` into k groups, started from members spread evenly through
/// the list (the sample is already spread over every keyframe). Returns the groups.
std::vector<std::vector<std::uint32_t>> k_majority(const std::vector<BinaryDescriptor>& sample,
                                                   const std::vector<std::uint32_t>& members,
                                                   std::size_t k) {
  std::vector<BinaryDescriptor> centres(k);
  for (std::size_t c = 0; c < k; ++c) centres[c] = sample[members[c * members.size() / k]];
  std::vector<std::uint32_t> assignment(members.size(), 0);
  std::vector<std::vector<std::uint32_t>> groups;
  for (int it = 0; it < kIterations; ++it) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, members.size(), 256),
                      [&](const tbb::blocked_range<std::size_t>& range) {
                        for (std::size_t i = range.begin(); i < range.end(); ++i)
                          assignment[i] = std::uint32_t(nearest(centres, sample[members[i]]));
                      });
    groups.assign(k, {});
    for (std::size_t i = 0; i < members.size(); ++i) groups[assignment[i]].push_back(members[i]);
    for (std::size_t c = 0; c < k; ++c) {
      if (!groups[c].empty()) centres[c] = majority(sample, groups[c]);
    }
  }
  groups.erase(std::remove_if(groups.begin(), groups.end(),
                              [](const std::vector<std::uint32_t>& g) { return g.empty(); }),
               groups.end());
  return groups;
}

}  // namespace

Vocabulary::Vocabulary(const std::vector<BinaryDescriptor>& sample, int branching, int levels)
    : branching_(branching), levels_(levels) {
  std::vector<std::uint32_t> all(sample.size());
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = std::uint32_t(i);
  nodes_.emplace_back();
  if (!sample.empty()) nodes_[0].centre = majority(sample, all);
  build(sample, 0, all, 0);
}

void Vocabulary::build(const std::vector<BinaryDescriptor>& sample, std::uint32_t node,
                       const std::vector<std::uint32_t>& members, int level) {
  if (level == levels_ || members.size() <= std::size_t(branching_)) {
    nodes_[node].word = words_++;
    return;
  }
  const std::vector<std::vector<std::uint32_t>> groups =
      k_majority(sample, members, std::size_t(branching_));
  const std::uint32_t first = std::uint32_t(nodes_.size());
  nodes_[node].first_child = first;
  nodes_[node].children = std::uint32_t(groups.size());
  for (const auto& group : groups) {
    Node child;
    child.centre = majority(sample, group);
    nodes_.push_back(child);
  }
  for (std::size_t g = 0; g < groups.size(); ++g)
    build(sample, first + std::uint32_t(g), groups[g], level + 1);
}

std::uint32_t Vocabulary::word(const BinaryDescriptor& d) const {
  std::uint32_t node = 0;
  while (nodes_[node].children > 0) {
    std::uint32_t best = nodes_[node].first_child;
    int best_distance = 257;
    for (std::uint32_t c = 0; c < nodes_[node].children; ++c) {
      const std::uint32_t child = nodes_[node].first_child + c;
      const int distance = hamming(nodes_[child].centre, d);
      if (distance < best_distance) {
        best_distance = distance;
        best = child;
      }
    }
    node = best;
  }
  return nodes_[node].word;
}

WordCounts word_counts(const Vocabulary& vocabulary, const Keyframe& keyframe) {
  WordCounts counts;
  for (const BinaryDescriptor& d : keyframe.descriptors) counts[vocabulary.word(d)] += 1;
  return counts;
}

std::vector<WordVector> tf_idf_vectors(const std::vector<WordCounts>& counts, std::size_t words) {
  // idf(w) = log(N / n_w) over these keyframes, which needs them all.
  std::vector<double> documents(words, 0);
  for (const auto& c : counts) {
    for (const auto& [word, n] : c) documents[word] += 1;
  }
  std::vector<WordVector> vectors(counts.size());
  for (std::size_t k = 0; k < counts.size(); ++k) {
    double norm = 0;
    for (const auto& [word, n] : counts[k]) {
      const double weight = n * std::log(double(counts.size()) / documents[word]);
      if (weight <= 0) continue;  // a word in every keyframe tells none apart
      vectors[k].entries.emplace_back(word, weight);
      norm += weight;
    }
    for (auto& entry : vectors[k].entries) entry.second /= norm;
  }
  return vectors;
}

double similarity(const WordVector& a, const WordVector& b) {
  // For non-negative L1-normalised vectors 1 - |a - b|_1 / 2 is the sum of the smaller weight of
  // each word both hold.
  double s = 0;
  auto i = a.entries.begin(), j = b.entries.begin();
  while (i != a.entries.end() && j != b.entries.end()) {
    if (i->first < j->first) {
      ++i;
    } else if (j->first < i->first) {
      ++j;
    } else {
      s += std::min(i->second, j->second);
      ++i;
      ++j;
    }
  }
  return s;
}

}  // namespace mm::loops
