#include "multimesh/deform/keyframes.h"

#include <string>

#include "multimesh/data/error.h"

namespace mm::deform {

std::vector<std::size_t> select_keyframes(const Trajectory& trajectory,
                                          const KeyframeSelection& options) {
  if (options.stride < 0) {
    throw InputError("keyframe stride must be >= 0, got " + std::to_string(options.stride));
  }
  if (options.stride == 0 && !(options.min_translation > 0 && options.min_rotation > 0)) {
    throw InputError("keyframe motion thresholds must be > 0 (translation " +
                     std::to_string(options.min_translation) + " m, rotation " +
                     std::to_string(options.min_rotation) + " rad)");
  }
  const std::vector<StampedPose>& poses = trajectory.poses();
  std::vector<std::size_t> selected;
  if (poses.empty()) return selected;
  selected.push_back(0);
  for (std::size_t i = 1; i < poses.size(); ++i) {
    bool take = false;
    if (options.stride > 0) {
      take = i % static_cast<std::size_t>(options.stride) == 0;
    } else {
      // Motion since the last keyframe, not since the previous pose: slow drifts add up.
      const Pose& last = poses[selected.back()].pose;
      const double moved = (poses[i].pose.translation() - last.translation()).norm();
      take = moved >= options.min_translation ||
             rotation_angle_between(last, poses[i].pose) >= options.min_rotation;
    }
    if (take) selected.push_back(i);
  }
  if (selected.back() != poses.size() - 1) selected.push_back(poses.size() - 1);
  return selected;
}

}  // namespace mm::deform
