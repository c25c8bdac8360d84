#pragma once
// Whether an alignment is to be trusted: tests on what the alignment itself measured.

#include <deque>

#include "alignment.h"
#include "multimesh/data/odometry_stats.h"
#include "multimesh/data/pose.h"

namespace mm::odometry {

struct OdometryOptions;

/// The point-to-plane rms of a segment's recent tracked frames, the yardstick of "large".
class ResidualHistory {
 public:
  explicit ResidualHistory(int length) : length_(length) {}
  void add(double rms);
  void clear() { recent_.clear(); }
  /// Median of the recent values; 0 while there are fewer than a few (no yardstick yet).
  double median() const;

 private:
  int length_;
  std::deque<double> recent_;
};

/// kNone, or why `alignment` (which moved the camera by `motion` in `dt` seconds, against a
/// reference of `reference_points` valid points) is not trusted.
TrackingFailure detect_failure(const AlignmentResult& alignment, const Pose& motion, double dt,
                               std::size_t reference_points, const ResidualHistory& history,
                               const OdometryOptions& options);

}  // namespace mm::odometry
