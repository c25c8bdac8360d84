#pragma once
// Keyframe selection for the deformation graph: which poses of a trajectory become keyframe nodes.

#include <cstddef>
#include <vector>

#include "multimesh/data/trajectory.h"

namespace mm::deform {

struct KeyframeSelection {
  /// If > 0, every `stride`-th pose is a keyframe and the motion thresholds are ignored.
  int stride = 0;
  /// Otherwise a pose becomes a keyframe when the camera has moved this far (metres) ...
  double min_translation = 0.25;
  /// ... or turned this much (radians; 0.26 rad = 15 degrees) since the last keyframe.
  double min_rotation = 0.26;
};

/// Indices into `trajectory.poses()` of the keyframes, increasing. The first pose is always a
/// keyframe and so is the last one (the end of a trajectory is where drift is largest), so a
/// non-empty trajectory gives at least one keyframe. Throws InputError on non-positive thresholds
/// when stride is 0.
std::vector<std::size_t> select_keyframes(const Trajectory& trajectory,
                                          const KeyframeSelection& options = {});

}  // namespace mm::deform
