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

void LoopOptions::check() const {
  auto require = [](bool ok, const char* what) {
    if (!ok) throw InputError(std::string("loop detection option ") + what);
  };
  require(vocabulary_branching >= 2, "vocabulary_branching must be >= 2");
  require(vocabulary_levels >= 1 && vocabulary_levels <= 4, "vocabulary_levels must be in [1, 4]");
  require(vocabulary_training_descriptors >= 100, "vocabulary_training_descriptors must be >= 100");
  require(candidates_per_keyframe >= 1, "candidates_per_keyframe must be >= 1");
  require(min_time_gap_s >= 0, "min_time_gap_s must be >= 0");
  require(max_descriptor_distance > 0 && max_descriptor_distance <= 256,
          "max_descriptor_distance must be in (0, 256]");
  require(ratio > 0 && ratio <= 1, "ratio must be in (0, 1]");
  require(ransac_iterations >= 1, "ransac_iterations must be >= 1");
  require(ransac_inlier_distance_m > 0, "ransac_inlier_distance_m must be > 0");
  require(min_inliers >= 3, "min_inliers must be >= 3");
  require(min_overlap >= 0 && min_overlap <= 1, "min_overlap must be in [0, 1]");
  require(max_rms_m > 0, "max_rms_m must be > 0");
  require(min_conditioning >= 0, "min_conditioning must be >= 0");
  require(max_icp_correction_m > 0, "max_icp_correction_m must be > 0");
  require(max_icp_correction_deg > 0, "max_icp_correction_deg must be > 0");
  require(max_free_space_violation >= 0 && max_free_space_violation <= 1,
          "max_free_space_violation must be in [0, 1]");
  require(icp.max_iterations >= 1 && icp.final_gate > 0 && icp.initial_gate >= icp.final_gate,
          "icp needs max_iterations >= 1 and initial_gate >= final_gate > 0");
}

namespace {

struct Flattened {
  std::vector<const Keyframe*> keyframes;
  std::vector<KeyframeRef> refs;
};

Flattened flatten(const std::vector<RobotKeyframes>& robots) {
  Flattened f;
  for (std::size_t r = 0; r < robots.size(); ++r) {
    for (std::size_t k = 0; k < robots[r].keyframes.size(); ++k) {
      f.keyframes.push_back(&robots[r].keyframes[k]);
      f.refs.push_back({r, k});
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

/// Keyframe q's best-scoring others, neighbours along the same robot's path left out.
std::vector<std::pair<double, std::size_t>> best_matches(const Flattened& f,
                                                         const std::vector<WordVector>& vectors,
                                                         std::size_t q, const LoopOptions& o) {
  std::vector<std::pair<double, std::size_t>> scored;
  for (std::size_t k = 0; k < f.keyframes.size(); ++k) {
    if (k == q) continue;
    if (f.refs[k].robot == f.refs[q].robot &&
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
  std::vector<CandidatePair> candidates;
  for (const auto& [pair, score] : pairs)
    candidates.push_back({f.refs[pair.first], f.refs[pair.second], score});
  if (stats != nullptr) {
    stats->keyframes = f.keyframes.size();
    stats->candidates = candidates.size();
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
