#include "multimesh/loops/detect.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <tuple>
#include <type_traits>

#include "keyframe_messages.h"
#include "multimesh/data/error.h"
#include "multimesh/data/progress.h"
#include "multimesh/data/splitmix.h"
#include "multimesh/data/stopwatch.h"
#include "verification.h"
#include "vocabulary.h"

namespace mm::loops {

namespace {

/// What every rank knows of every keyframe (robots in order, keyframes in order): whose it is,
/// when, on which segment of its robot's path, how many descriptors it has.
struct KeyframeIndex {
  std::vector<KeyframeRef> refs;
  std::vector<double> stamps;
  std::vector<std::size_t> segments;
  std::vector<std::size_t> descriptors;
  std::size_t size() const { return refs.size(); }
};

RankShare my_robots(const std::vector<RobotKeyframes>& robots, const Exchange& ranks) {
  return share_of_rank(robots.size(), ranks.rank(), ranks.size());
}

int owner_of(const KeyframeRef& ref, const std::vector<RobotKeyframes>& robots, int ranks) {
  return owner_of_item(ref.robot, robots.size(), ranks);
}

/// Every rank's keyframes described to every rank (all_gather; the ranks own contiguous blocks of
/// robots, so rank order is robot order).
KeyframeIndex index_keyframes(const std::vector<RobotKeyframes>& robots, Exchange& ranks) {
  const RankShare mine = my_robots(robots, ranks);
  MessageWriter message;
  for (std::size_t r = mine.begin; r < mine.end; ++r) {
    message.put<std::uint64_t>(robots[r].keyframes.size());
    for (const Keyframe& k : robots[r].keyframes) {
      message.put(k.stamp);
      message.put<std::uint64_t>(robots[r].segment_of(k.stamp));
      message.put<std::uint64_t>(k.descriptors.size());
    }
  }
  const std::vector<std::string> all = ranks.all_gather(message.take());
  KeyframeIndex index;
  for (int rank = 0; rank < ranks.size(); ++rank) {
    MessageReader theirs(all[rank]);
    const RankShare share = share_of_rank(robots.size(), rank, ranks.size());
    for (std::size_t r = share.begin; r < share.end; ++r) {
      const auto keyframes = theirs.get<std::uint64_t>();
      for (std::size_t k = 0; k < keyframes; ++k) {
        index.refs.push_back({r, k});
        index.stamps.push_back(theirs.get<double>());
        index.segments.push_back(theirs.get<std::uint64_t>());
        index.descriptors.push_back(theirs.get<std::uint64_t>());
      }
    }
  }
  return index;
}

/// Every stride-th descriptor of all keyframes, so the words cover every robot's places: each
/// rank picks those of its own keyframes and every rank gets the whole sample, in keyframe order.
std::vector<BinaryDescriptor> training_sample(const KeyframeIndex& index,
                                              const std::vector<RobotKeyframes>& robots,
                                              std::size_t wanted, Exchange& ranks) {
  std::size_t total = 0;
  for (std::size_t n : index.descriptors) total += n;
  const std::size_t stride = std::max<std::size_t>(1, total / std::max<std::size_t>(wanted, 1));
  const RankShare mine = my_robots(robots, ranks);
  std::vector<BinaryDescriptor> picked;
  std::size_t n = 0;  // the running index of descriptors over all keyframes
  for (std::size_t k = 0; k < index.size(); ++k) {
    const KeyframeRef& ref = index.refs[k];
    if (!mine.holds(ref.robot)) {
      n += index.descriptors[k];
      continue;
    }
    for (const BinaryDescriptor& d : robots[ref.robot].keyframes[ref.keyframe].descriptors) {
      if (n++ % stride == 0) picked.push_back(d);
    }
  }
  MessageWriter message;
  message.put_array(picked.data(), picked.size());
  std::vector<BinaryDescriptor> sample;
  for (const std::string& theirs : ranks.all_gather(message.take())) {
    const std::size_t first = sample.size();
    sample.resize(first + theirs.size() / sizeof(BinaryDescriptor));
    MessageReader reader(theirs);
    reader.get_array(sample.data() + first, sample.size() - first);
  }
  return sample;
}

/// Each keyframe's word counts, counted where the keyframe is and gathered on rank 0 in keyframe
/// order (empty on the other ranks).
std::vector<WordCounts> gather_word_counts(const Vocabulary& vocabulary, const KeyframeIndex& index,
                                           const std::vector<RobotKeyframes>& robots,
                                           Exchange& ranks) {
  const RankShare mine = my_robots(robots, ranks);
  std::vector<std::size_t> my_keyframes;
  for (std::size_t k = 0; k < index.size(); ++k) {
    if (mine.holds(index.refs[k].robot)) my_keyframes.push_back(k);
  }
  std::vector<WordCounts> counts(my_keyframes.size());
  tbb::parallel_for(std::size_t(0), my_keyframes.size(), [&](std::size_t i) {
    const KeyframeRef& ref = index.refs[my_keyframes[i]];
    counts[i] = word_counts(vocabulary, robots[ref.robot].keyframes[ref.keyframe]);
  });
  if (ranks.size() == 1) return counts;
  MessageWriter message;
  for (const WordCounts& c : counts) {
    message.put<std::uint64_t>(c.size());
    for (const auto& [word, n] : c) {
      message.put(word);
      message.put(n);
    }
  }
  std::vector<std::string> to_rank(ranks.size());
  to_rank[0] = message.take();
  const std::vector<std::string> received = ranks.all_to_all(to_rank);
  if (ranks.rank() != 0) return {};
  std::vector<WordCounts> all;
  for (const std::string& theirs : received) {
    MessageReader reader(theirs);
    while (!reader.at_end()) {
      WordCounts& c = all.emplace_back();
      const auto words = reader.get<std::uint64_t>();
      for (std::uint64_t w = 0; w < words; ++w) {
        const auto word = reader.get<std::uint32_t>();
        c[word] = reader.get<double>();
      }
    }
  }
  return all;
}

/// Keyframe q's best-scoring others, neighbours along the same segment of the robot's path left
/// out.
std::vector<std::pair<double, std::size_t>> best_matches(const KeyframeIndex& f,
                                                         const std::vector<WordVector>& vectors,
                                                         std::size_t q, const LoopOptions& o) {
  std::vector<std::pair<double, std::size_t>> scored;
  for (std::size_t k = 0; k < f.size(); ++k) {
    if (k == q) continue;
    // Neighbours along one segment of one robot's path are the odometry's; across a break that
    // the tracker did not bridge, nothing else joins them.
    if (f.refs[k].robot == f.refs[q].robot && f.segments[k] == f.segments[q] &&
        std::abs(f.stamps[k] - f.stamps[q]) < o.min_time_gap_s)
      continue;
    scored.emplace_back(similarity(vectors[q], vectors[k]), k);
  }
  const std::size_t n = std::min(o.candidates_per_keyframe, scored.size());
  // Highest score first; equal scores by index, so the choice does not depend on the threads.
  std::partial_sort(scored.begin(), scored.begin() + std::ptrdiff_t(n), scored.end(),
                    [](const auto& a, const auto& b) {
                      return a.first > b.first || (a.first == b.first && a.second < b.second);
                    });
  scored.resize(n);
  return scored;
}

/// Relocalisation across each break the tracker did not bridge: the last keyframes of a robot's
/// segment paired with the first ones of its next, whatever place recognition scores them, so
/// that the frames on either side of a break are registered to each other wherever the images
/// allow. Pairs as indices into `f`, first < second.
std::vector<std::pair<std::size_t, std::size_t>> relocalisation_pairs(const KeyframeIndex& f,
                                                                      const LoopOptions& o) {
  std::vector<std::pair<std::size_t, std::size_t>> pairs;
  for (std::size_t k = 1; k < f.size(); ++k) {
    if (f.refs[k].robot != f.refs[k - 1].robot || f.segments[k] == f.segments[k - 1]) continue;
    // k is the first keyframe after a break: pair the segment before it with the one after.
    for (std::size_t b = 0; b < o.relocalisation_keyframes && b < k; ++b) {
      const std::size_t before = k - 1 - b;
      if (f.refs[before].robot != f.refs[k].robot || f.segments[before] != f.segments[k - 1]) break;
      for (std::size_t a = 0; a < o.relocalisation_keyframes && k + a < f.size(); ++a) {
        const std::size_t after = k + a;
        if (f.refs[after].robot != f.refs[k].robot || f.segments[after] != f.segments[k]) break;
        pairs.emplace_back(before, after);
      }
    }
  }
  return pairs;
}

/// On rank 0, from every keyframe's word vector: the candidate pairs, sorted, each once.
std::vector<CandidatePair> candidates_of(const KeyframeIndex& f,
                                         const std::vector<WordVector>& vectors,
                                         const LoopOptions& options, LoopStats& stats) {
  std::vector<std::vector<std::pair<double, std::size_t>>> best(f.size());
  tbb::parallel_for(std::size_t(0), f.size(),
                    [&](std::size_t q) { best[q] = best_matches(f, vectors, q, options); });
  std::map<std::pair<std::size_t, std::size_t>, double> pairs;  // each pair once, sorted
  for (std::size_t q = 0; q < best.size(); ++q) {
    for (const auto& [score, k] : best[q]) pairs[{std::min(q, k), std::max(q, k)}] = score;
  }
  std::size_t relocalisations = 0;
  for (const auto& pair : relocalisation_pairs(f, options)) {
    relocalisations += pairs.count(pair) == 0;
    pairs.emplace(pair, similarity(vectors[pair.first], vectors[pair.second]));
  }
  std::vector<CandidatePair> candidates;
  for (const auto& [pair, score] : pairs)
    candidates.push_back({f.refs[pair.first], f.refs[pair.second], score});
  stats.keyframes = f.size();
  stats.candidates = candidates.size();
  stats.relocalisation_candidates = relocalisations;
  return candidates;
}

/// Rank 0's candidates on every rank.
std::vector<CandidatePair> broadcast_candidates(std::vector<CandidatePair> candidates,
                                                Exchange& ranks) {
  if (ranks.size() == 1) return candidates;
  static_assert(std::is_trivially_copyable_v<CandidatePair>);
  MessageWriter message;
  message.put_array(candidates.data(), candidates.size());
  const std::string all = ranks.broadcast(message.take());
  candidates.resize(all.size() / sizeof(CandidatePair));
  MessageReader reader(all);
  reader.get_array(candidates.data(), candidates.size());
  return candidates;
}

/// The candidates retrieved over the ranks (every rank gets them all), with the stats of it.
std::vector<CandidatePair> retrieve_over_ranks(const std::vector<RobotKeyframes>& robots,
                                               const LoopOptions& options, LoopStats& stats,
                                               Exchange& ranks) {
  options.check();
  ranks.set_stage("loop_descriptors");
  Stopwatch clock;
  const KeyframeIndex index = index_keyframes(robots, ranks);
  const Vocabulary vocabulary(
      training_sample(index, robots, options.vocabulary_training_descriptors, ranks),
      options.vocabulary_branching, options.vocabulary_levels);
  const std::vector<WordCounts> counts = gather_word_counts(vocabulary, index, robots, ranks);
  std::vector<CandidatePair> candidates;
  if (ranks.rank() == 0) {
    const std::vector<WordVector> vectors = tf_idf_vectors(counts, vocabulary.words());
    stats.seconds_vocabulary = clock.seconds();
    clock.restart();
    candidates = candidates_of(index, vectors, options, stats);
    stats.seconds_retrieval = clock.seconds();
  }
  return broadcast_candidates(std::move(candidates), ranks);
}

/// The rank that verifies a candidate: the owner of its first keyframe, to which the owner of the
/// second sends that keyframe.
int verifier_of(const CandidatePair& c, const std::vector<RobotKeyframes>& robots, int ranks) {
  return owner_of(c.first, robots, ranks);
}

using KeyframeStore = std::map<std::pair<std::size_t, std::size_t>, Keyframe>;

/// The keyframes of other ranks that this rank's candidates need, sent by their owners (each
/// keyframe once per rank that needs it).
KeyframeStore exchange_keyframes(const std::vector<CandidatePair>& candidates,
                                 const std::vector<RobotKeyframes>& robots, Exchange& ranks) {
  std::vector<std::set<std::pair<std::size_t, std::size_t>>> wanted_by(ranks.size());
  for (const CandidatePair& c : candidates) {
    const int verifier = verifier_of(c, robots, ranks.size());
    if (owner_of(c.second, robots, ranks.size()) == ranks.rank() && verifier != ranks.rank())
      wanted_by[verifier].insert({c.second.robot, c.second.keyframe});
  }
  std::vector<std::string> to_rank(ranks.size());
  for (int r = 0; r < ranks.size(); ++r) {
    MessageWriter message;
    for (const auto& [robot, keyframe] : wanted_by[r]) {
      message.put<std::uint64_t>(robot);
      message.put<std::uint64_t>(keyframe);
      put_keyframe(message, robots[robot].keyframes[keyframe]);
    }
    to_rank[r] = message.take();
  }
  KeyframeStore store;
  for (const std::string& theirs : ranks.all_to_all(to_rank)) {
    MessageReader reader(theirs);
    while (!reader.at_end()) {
      const auto robot = reader.get<std::uint64_t>();
      const auto keyframe = reader.get<std::uint64_t>();
      store.emplace(std::make_pair(robot, keyframe), get_keyframe(reader));
    }
  }
  return store;
}

/// This rank's candidates verified (parallel, deterministic: each pair's RANSAC has its own
/// seed), as (candidate index, result).
std::vector<std::pair<std::size_t, Verification>> verify_mine(
    const std::vector<CandidatePair>& candidates, const std::vector<RobotKeyframes>& robots,
    const KeyframeStore& received, const LoopOptions& options, const Exchange& ranks) {
  std::vector<std::size_t> mine;
  for (std::size_t c = 0; c < candidates.size(); ++c) {
    if (verifier_of(candidates[c], robots, ranks.size()) == ranks.rank()) mine.push_back(c);
  }
  const auto keyframe = [&](const KeyframeRef& ref) -> const Keyframe& {
    const auto it = received.find({ref.robot, ref.keyframe});
    return it != received.end() ? it->second : robots[ref.robot].keyframes[ref.keyframe];
  };
  std::vector<std::pair<std::size_t, Verification>> results(mine.size());
  Progress progress("loop verification", mine.size(), "candidates");
  // In blocks, so that the progress line (not thread-safe) is advanced from this thread only.
  constexpr std::size_t kBlock = 32;
  for (std::size_t begin = 0; begin < mine.size(); begin += kBlock) {
    const std::size_t end = std::min(begin + kBlock, mine.size());
    tbb::parallel_for(begin, end, [&](std::size_t i) {
      const CandidatePair& p = candidates[mine[i]];
      const std::uint64_t seed = splitmix64(p.first.robot * 0x10000 + p.first.keyframe) ^
                                 splitmix64(p.second.robot * 0x10000 + p.second.keyframe + 1);
      Verification v =
          verify_pair(robots[p.first.robot].robot_id, keyframe(p.first),
                      robots[p.second.robot].robot_id, keyframe(p.second), options, seed);
      v.evidence.score = p.score;
      results[i] = {mine[i], std::move(v)};
    });
    progress.advance(end - begin);
  }
  progress.finish();
  return results;
}

void put_verification(MessageWriter& m, std::size_t candidate, const Verification& v) {
  const ClosureEvidence& e = v.evidence;
  m.put<std::uint64_t>(candidate);
  m.put(v.verdict);
  m.put_string(e.closure.robot_i);
  m.put(e.closure.stamp_i);
  m.put_string(e.closure.robot_j);
  m.put(e.closure.stamp_j);
  m.put_array(e.closure.T_ci_cj.matrix().data(), 16);
  m.put<std::uint64_t>(e.closure.line);
  m.put_array(e.information.data(), 36);
  m.put<std::uint64_t>(e.inliers);
  m.put(e.score);
  m.put(e.overlap);
  m.put(e.rms);
}

std::pair<std::size_t, Verification> get_verification(MessageReader& m) {
  std::pair<std::size_t, Verification> out;
  out.first = m.get<std::uint64_t>();
  Verification& v = out.second;
  ClosureEvidence& e = v.evidence;
  v.verdict = m.get<Verdict>();
  e.closure.robot_i = m.get_string();
  e.closure.stamp_i = m.get<double>();
  e.closure.robot_j = m.get_string();
  e.closure.stamp_j = m.get<double>();
  m.get_array(e.closure.T_ci_cj.matrix().data(), 16);
  e.closure.line = m.get<std::uint64_t>();
  m.get_array(e.information.data(), 36);
  e.inliers = m.get<std::uint64_t>();
  e.score = m.get<double>();
  e.overlap = m.get<double>();
  e.rms = m.get<double>();
  return out;
}

/// Every rank's verdicts on rank 0, in candidate order (empty on the other ranks).
std::vector<Verification> gather_verifications(
    std::vector<std::pair<std::size_t, Verification>> mine, std::size_t candidates,
    Exchange& ranks) {
  std::vector<Verification> all(ranks.rank() == 0 ? candidates : 0);
  if (ranks.size() == 1) {
    for (auto& [c, v] : mine) all[c] = std::move(v);
    return all;
  }
  MessageWriter message;
  for (const auto& [c, v] : mine) put_verification(message, c, v);
  std::vector<std::string> to_rank(ranks.size());
  to_rank[0] = message.take();
  const std::vector<std::string> received = ranks.all_to_all(to_rank);
  if (ranks.rank() != 0) return all;
  for (const std::string& theirs : received) {
    MessageReader reader(theirs);
    while (!reader.at_end()) {
      auto [c, v] = get_verification(reader);
      all[c] = std::move(v);
    }
  }
  return all;
}

}  // namespace

std::vector<CandidatePair> retrieve_candidates(const std::vector<RobotKeyframes>& robots,
                                               const LoopOptions& options, LoopStats* stats) {
  SingleProcess one;
  LoopStats mine;
  std::vector<CandidatePair> candidates = retrieve_over_ranks(robots, options, mine, one);
  if (stats != nullptr) *stats = mine;
  return candidates;
}

LoopDetection detect_loop_closures(const std::vector<RobotKeyframes>& robots,
                                   const LoopOptions& options) {
  SingleProcess one;
  return detect_loop_closures(robots, options, one);
}

LoopDetection detect_loop_closures(const std::vector<RobotKeyframes>& robots,
                                   const LoopOptions& options, Exchange& ranks) {
  LoopDetection out;
  const std::vector<CandidatePair> candidates =
      retrieve_over_ranks(robots, options, out.stats, ranks);
  ranks.set_stage("loop_verification");
  Stopwatch clock;
  const KeyframeStore received = exchange_keyframes(candidates, robots, ranks);
  const std::vector<Verification> results = gather_verifications(
      verify_mine(candidates, robots, received, options, ranks), candidates.size(), ranks);
  if (ranks.rank() != 0) return {};
  for (const Verification& v : results) {
    if (v.verdict == Verdict::kVerified || v.verdict == Verdict::kRegistrationRejected)
      ++out.stats.feature_verified;
    if (v.verdict == Verdict::kVerified) out.closures.push_back(v.evidence);
  }
  out.stats.verified = out.closures.size();
  out.stats.seconds_verification = clock.seconds();
  // Candidates come sorted by robot and keyframe index, and closures keep that order, which is
  // (robot_i, stamp_i, robot_j, stamp_j) since keyframes are in time order.
  return out;
}

}  // namespace mm::loops
