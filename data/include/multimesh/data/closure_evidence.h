#pragma once
// What a loop-closure detector measured of each closure it wrote to loop_closures.txt: the
// registration's 6x6 information, the feature inliers and the retrieval score (docs/loops.md
// gives the file format). Kept beside loop_closures.txt, whose format is fixed.

#include <Eigen/Core>
#include <cstddef>
#include <filesystem>
#include <vector>

#include "multimesh/data/dataset.h"

namespace mm {

struct ClosureEvidence {
  LoopClosure closure;
  /// Of T_ci_cj perturbed on the right (T exp(delta), delta in frame j's camera), ordered
  /// (translation in metres, rotation vector in radians).
  Eigen::Matrix<double, 6, 6> information = Eigen::Matrix<double, 6, 6>::Zero();
  std::size_t inliers = 0;  ///< feature matches consistent with the closure (3D-3D RANSAC)
  double score = 0;         ///< place-recognition similarity of the two frames, in [0, 1]
  double overlap = 0;       ///< share of frame j's depth samples paired with frame i's surface
  double rms = 0;           ///< point-to-plane residual of the registration, metres
};

/// `robot_i stamp_i robot_j stamp_j inliers score overlap rms` and the 21 entries of the
/// information's upper triangle, row by row. Written whole or not at all.
void write_closure_evidence(const std::filesystem::path& file,
                            const std::vector<ClosureEvidence>& closures);
/// Reads what write_closure_evidence wrote; the closures' poses are left as identity (they are in
/// loop_closures.txt, in the same order). Throws InputError (file:line) on a malformed line or an
/// information matrix that is not finite.
std::vector<ClosureEvidence> read_closure_evidence(const std::filesystem::path& file);

}  // namespace mm
