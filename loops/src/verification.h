#pragma once
// Private to loops/: geometric verification of a candidate pair of keyframes. Features matched by
// descriptor are checked for one rigid motion (3D-3D RANSAC), which the two depth images then
// refine (point-to-plane ICP) and must confirm (overlap, residual, conditioning, free space).

#include <cstdint>
#include <optional>
#include <vector>

#include "multimesh/data/closure_evidence.h"
#include "multimesh/data/pose.h"
#include "multimesh/loops/detect.h"

namespace mm::loops {

struct FeatureMatch {
  std::uint32_t target = 0, source = 0;  ///< feature indices in the two keyframes
};

/// Mutual nearest neighbours by Hamming distance that pass the ratio test and the distance cap.
std::vector<FeatureMatch> match_features(const Keyframe& target, const Keyframe& source,
                                         const LoopOptions& options);

struct RigidFit {
  Pose T_target_source = Pose::Identity();
  std::size_t inliers = 0;
};

/// The rigid motion that most matches agree with (their points within ransac_inlier_distance_m),
/// refitted to its inliers. Empty if fewer than min_inliers agree. Deterministic for a seed.
std::optional<RigidFit> fit_rigid_motion(const Keyframe& target, const Keyframe& source,
                                         const std::vector<FeatureMatch>& matches,
                                         const LoopOptions& options, std::uint64_t seed);

/// The share of `source`'s points (placed by T_target_source) that lie in front of what `target`
/// measured, in space its camera saw to be empty, among those it saw at all.
double free_space_violation(const Keyframe& target, const Keyframe& source,
                            const Pose& T_target_source);

enum class Verdict { kTooFewMatches, kNoRigidMotion, kRegistrationRejected, kVerified };

struct Verification {
  Verdict verdict = Verdict::kTooFewMatches;
  ClosureEvidence evidence;  ///< filled when verified
};

/// All the checks, in order; the closure is T_target_source (robot ids and stamps filled).
Verification verify_pair(const std::string& target_robot, const Keyframe& target,
                         const std::string& source_robot, const Keyframe& source,
                         const LoopOptions& options, std::uint64_t seed);

}  // namespace mm::loops
