#pragma once
// Dense alignment of a frame to a reference (the keyframe): Gauss-Newton over the point-to-plane
// and photometric residuals, coarse to fine.

#include <cstddef>

#include "multimesh/data/pose.h"
#include "rgbd_pyramid.h"

namespace mm::odometry {

struct OdometryOptions;

struct AlignmentResult {
  Pose T_reference_current = Pose::Identity();
  std::size_t samples = 0;            ///< current points with a normal, finest level
  std::size_t pairs = 0;              ///< of those, paired by association at the last step
  std::size_t inliers = 0;            ///< of those, with weight > 0
  std::size_t photometric_pairs = 0;  ///< pixels with weight > 0 in the photometric term
  double geometric_rms_m = 0;         ///< of the inliers' point-to-plane residuals
  double photometric_rms = 0;         ///< of the photometric pairs' intensity residuals
  double conditioning = 0;            ///< of the whole information (odometry_stats.h)
  double geometric_conditioning = 0;  ///< of the point-to-plane term alone
  /// With measure_colour_pull: the chi-square, in the point-to-plane information, of the step
  /// that term alone would take from the final pose (how far the colour held the pose from the
  /// geometry's optimum); 0 otherwise or without photometric pairs.
  double colour_pull = 0;
  int iterations = 0;
};

/// Refines T_reference_current from `guess`. Deterministic whatever the thread count.
/// measure_colour_pull: report AlignmentResult::colour_pull.
AlignmentResult align_frames(const RgbdPyramid& reference, const RgbdPyramid& current,
                             const Pose& guess, const OdometryOptions& options,
                             bool measure_colour_pull = false);

}  // namespace mm::odometry
