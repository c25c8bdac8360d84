#pragma once
// Loop-closure detection across every keyframe of every robot (docs/loops.md): place recognition
// with a bag of binary words trained on the keyframes' own descriptors (tf-idf, as DBoW2 of
// Galvez-Lopez and Tardos, 2012), geometric verification of each candidate by 3D-3D RANSAC on
// matched features with depth, then point-to-plane ICP of the two depth images for the final
// relative pose and its information. The robots meet here.

#include <cstddef>
#include <vector>

#include "multimesh/data/closure_evidence.h"
#include "multimesh/data/exchange.h"
#include "multimesh/loops/keyframes.h"
#include "multimesh/registration/icp.h"

namespace mm::loops {

struct LoopOptions {
  // Place recognition.
  int vocabulary_branching = 64;  ///< a tree of branching^levels words: 4096 by default
  int vocabulary_levels = 2;
  std::size_t vocabulary_training_descriptors = 60000;  ///< spread evenly over all keyframes
  std::size_t candidates_per_keyframe = 5;  ///< best-scoring other keyframes verified per keyframe
  /// Keyframes of one robot closer in time than this are neighbours along its path (odometry's
  /// business), not loop-closure candidates, unless a break in its odometry lies between them
  /// (RobotKeyframes::segment_starts).
  double min_time_gap_s = 3.0;
  /// Across each break in a robot's odometry that the tracker did not bridge, this many of the
  /// last keyframes before it are verified against as many of the first after it, whatever place
  /// recognition scores them: relocalisation, by the same verification as any candidate.
  std::size_t relocalisation_keyframes = 3;

  // Geometric verification on the features.
  double max_descriptor_distance = 64;  ///< bits of 256
  double ratio = 0.8;  ///< best match's distance below this fraction of the second best's
  int ransac_iterations = 500;
  double ransac_inlier_distance_m = 0.05;
  std::size_t min_inliers = 15;  ///< a count, not a fraction: few good matches are still few

  // Registration of the depth images and its checks.
  registration::IcpOptions icp;    ///< the point-to-plane ICP's own options (registration/icp.h)
  double min_overlap = 0.25;       ///< share of the source frame's samples paired
  double max_rms_m = 0.02;         ///< point-to-plane residual
  double min_conditioning = 1e-4;  ///< every direction of motion held by the surfaces
  double max_icp_correction_m = 0.10;  ///< ICP may move the feature pose this far, no further
  double max_icp_correction_deg = 6.0;
  /// Share of one frame's points that the other frame saw through (measured free space) that a
  /// closure may leave: a look-alike place aligned by its features puts surfaces where the other
  /// view saw none.
  double max_free_space_violation = 0.05;

  /// Throws InputError naming the first option out of range.
  void check() const;
};

struct LoopStats {
  std::size_t keyframes = 0;
  std::size_t candidates = 0;  ///< pairs proposed by place recognition or relocalisation
  std::size_t relocalisation_candidates = 0;  ///< of those, proposed across breaks alone
  std::size_t feature_verified = 0;           ///< of those, passed the 3D-3D RANSAC
  std::size_t verified = 0;                   ///< of those, passed the registration's checks
  double seconds_vocabulary = 0, seconds_retrieval = 0, seconds_verification = 0;
};

struct LoopDetection {
  /// In the order of the robots given, then of their keyframes (time): frame i is the earlier of
  /// the pair in that order.
  std::vector<ClosureEvidence> closures;
  LoopStats stats;
};

/// Candidate pairs proposed by place recognition, and across each unbridged break
/// (LoopOptions::relocalisation_keyframes), as indices into the flattened keyframe list
/// (robots in order, keyframes in order), first < second, sorted. Exposed for benchmarks that
/// verify the same candidates another way.
struct KeyframeRef {
  std::size_t robot = 0;
  std::size_t keyframe = 0;
};
struct CandidatePair {
  KeyframeRef first, second;
  double score = 0;
};
std::vector<CandidatePair> retrieve_candidates(const std::vector<RobotKeyframes>& robots,
                                               const LoopOptions& options,
                                               LoopStats* stats = nullptr);

/// Every verified closure between the robots' keyframes. Deterministic: the same for any number
/// of threads. Shows progress (candidates verified).
LoopDetection detect_loop_closures(const std::vector<RobotKeyframes>& robots,
                                   const LoopOptions& options);

/// The same over the ranks of `ranks` (every rank calls it alike), each holding the keyframes of
/// its own robots only: `robots` lists every robot in the same order on every rank, with its
/// robot_id and segment_starts, and keyframes for the robots of this rank's share
/// (share_of_rank over the robots). What passes between the ranks, the way Kimera-Multi's robots
/// share places: each keyframe's stamp, segment and descriptor count; the descriptors of the
/// vocabulary's training sample, which every rank then trains alike; each keyframe's word
/// counts (its compact descriptor) to rank 0, which retrieves the candidates and sends them to
/// every rank; then, for each candidate, the second keyframe (depth and features) to the owner of
/// the first, which verifies the pair; and the verdicts to rank 0. Rank 0 returns exactly what the
/// function above returns for every robot's keyframes; the other ranks an empty detection.
/// Traffic is counted under "loop_descriptors" and "loop_verification".
LoopDetection detect_loop_closures(const std::vector<RobotKeyframes>& robots,
                                   const LoopOptions& options, Exchange& ranks);

}  // namespace mm::loops
