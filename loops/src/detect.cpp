#include "multimesh/loops/detect.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <tuple>

#include "multimesh/data/error.h"
#include "multimesh/data/progress.h"
#include "multimesh/data/splitmix.h"
#include "multimesh/data/stopwatch.h"
#include "verification.h"
#include "vocabulary.h"

namespace mm::loops {

namespace {

struct Flattened {
  std::vector<const Keyframe*> keyframes;
  std::vector<KeyframeRef> refs;
  std::vector<std::size_t> segments;  ///< each keyframe's odometry segment in its robot
};

Flattened flatten(const std::vector<RobotKeyframes>& robots) {
  Flattened f;
  for (std::size_t r = 0; r < robots.size(); ++r) {
    for (std::size_t k = 0; k < robots[r].keyframes.size(); ++k) {
      f.keyframes.push_back(&robots[r].keyframes[k]);
      f.refs.push_back({r, k});
      f.segments.push_back(robots[r].segment_of(robots[r].keyframes[k].stamp));
    }
  }
  return f;
}

/// Every stride-th descriptor of all keyframes, so the words cover every robot's places.
std::vector<BinaryDescriptor> training_sample(const Flattened& f, std::size_t wanted) {
  std::size_t total = 0;
  for (const Keyframe* k : f.keyframes) total += k->descriptors.size();
  const std::size_t stride = std::max<std::size_t>(1, total / std::max<std::size_t>(wanted, 1));
  std::vector<BinaryDescriptor> sample;
  std::size_t n = 0;
  for (const Keyframe* k : f.keyframes) {
    for (const BinaryDescriptor& d : k->descriptors) {
      if (n++ % stride == 0) sample.push_back(d);
    }
  }
  return sample;
}

/// Keyframe q's best-scoring others, neighbours along the same segment of the robot's path left
/// out.
std::vector<std::pair<double, std::size_t>> best_matches(const Flattened& f,
                                                         const std::vector<WordVector>& vectors,
                                                         std::size_t q, const LoopOptions& o) {
  std::vector<std::pair<double, std::size_t>> scored;
  for (std::size_t k = 0; k < f.keyframes.size(); ++k) {
    if (k == q) continue;
    // Neighbours along one segment of one robot's path are the odometry's; across a break that
    // the tracker did not bridge, nothing else joins them.
    if (f.refs[k].robot == f.refs[q].robot && f.segments[k] == f.segments[q] &&
        std::abs(f.keyframes[k]->stamp - f.keyframes[q]->stamp) < o.min_time_gap_s)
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
std::vector<std::pair<std::size_t, std::size_t>> relocalisation_pairs(const Flattened& f,
                                                                      const LoopOptions& o) {
  std::vector<std::pair<std::size_t, std::size_t>> pairs;
  for (std::size_t k = 1; k < f.keyframes.size(); ++k) {
    if (f.refs[k].robot != f.refs[k - 1].robot || f.segments[k] == f.segments[k - 1]) continue;
    // k is the first keyframe after a break: pair the segment before it with the one after.
    for (std::size_t b = 0; b < o.relocalisation_keyframes && b < k; ++b) {
      const std::size_t before = k - 1 - b;
      if (f.refs[before].robot != f.refs[k].robot || f.segments[before] != f.segments[k - 1]) break;
      for (std::size_t a = 0; a < o.relocalisation_keyframes && k + a < f.keyframes.size(); ++a) {
        const std::size_t after = k + a;
        if (f.refs[after].robot != f.refs[k].robot || f.segments[after] != f.segments[k]) break;
        pairs.emplace_back(before, after);
      }
    }
  }
  return pairs;
}

}  // namespace

std::vector<CandidatePair> retrieve_candidates(const std::vector<RobotKeyframes>& robots,
                                               const LoopOptions& options, LoopStats* stats) {
  options.check();
  const Flattened f = flatten(robots);
  Stopwatch clock;
  const Vocabulary vocabulary(training_sample(f, options.vocabulary_training_descriptors),
                              options.vocabulary_branching, options.vocabulary_levels);
  const std::vector<WordVector> vectors = word_vectors(vocabulary, f.keyframes);
  const double seconds_vocabulary = clock.seconds();
  clock.restart();
  std::vector<std::vector<std::pair<double, std::size_t>>> best(f.keyframes.size());
  tbb::parallel_for(std::size_t(0), f.keyframes.size(),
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
  if (stats != nullptr) {
    stats->keyframes = f.keyframes.size();
    stats->candidates = candidates.size();
    stats->relocalisation_candidates = relocalisations;
    stats->seconds_vocabulary = seconds_vocabulary;
    stats->seconds_retrieval = clock.seconds();
  }
  return candidates;
}

LoopDetection detect_loop_closures(const std::vector<RobotKeyframes>& robots,
                                   const LoopOptions& options) {
  LoopDetection out;
  const std::vector<CandidatePair> candidates = retrieve_candidates(robots, options, &out.stats);
  Stopwatch clock;
  std::vector<Verification> results(candidates.size());
  Progress progress("loop verification", candidates.size(), "candidates");
  // In blocks, so that the progress line (not thread-safe) is advanced from this thread only.
  constexpr std::size_t kBlock = 32;
  for (std::size_t begin = 0; begin < candidates.size(); begin += kBlock) {
    const std::size_t end = std::min(begin + kBlock, candidates.size());
    tbb::parallel_for(begin, end, [&](std::size_t c) {
      const CandidatePair& p = candidates[c];
      const RobotKeyframes& a = robots[p.first.robot];
      const RobotKeyframes& b = robots[p.second.robot];
      const std::uint64_t seed = splitmix64(p.first.robot * 0x10000 + p.first.keyframe) ^
                                 splitmix64(p.second.robot * 0x10000 + p.second.keyframe + 1);
      results[c] = verify_pair(a.robot_id, a.keyframes[p.first.keyframe], b.robot_id,
                               b.keyframes[p.second.keyframe], options, seed);
      results[c].evidence.score = p.score;
    });
    progress.advance(end - begin);
  }
  progress.finish();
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
