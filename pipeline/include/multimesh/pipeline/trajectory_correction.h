#pragma once
// From optimised graph nodes to the optimised pose of every frame: the correction of the nearest
// nodes, interpolated in time, applied to each frame's odometry pose.

#include <vector>

#include "multimesh/data/pose.h"
#include "multimesh/data/trajectory.h"

namespace mm::pipeline {

/// One graph node of a robot: its odometry pose and its optimised world pose.
struct NodeCorrection {
  double stamp = 0;
  Pose T_odom_camera = Pose::Identity();
  Pose T_world_camera = Pose::Identity();
};

/// The correction C(t) = X_world * X_odom^-1 (maps the odometry frame to the world frame near time
/// t): at a node it is exact; between two nodes it is interpolated (translation linearly, rotation
/// by slerp) at the stamp's fraction of the interval; before the first node or after the last it is
/// that node's. `nodes` must be sorted by stamp and non-empty. With `segment_starts` (stamps where
/// the odometry starts again unrelated to what came before), a stamp takes the nodes of its own
/// segment only: the corrections of two segments are of two frames and are never mixed.
class TrajectoryCorrection {
 public:
  explicit TrajectoryCorrection(std::vector<NodeCorrection> nodes,
                                std::vector<double> segment_starts = {});

  Pose correction_at(double stamp) const;
  /// C(t) * T_odom_camera: the frame's optimised pose in the world frame.
  Pose correct(double stamp, const Pose& T_odom_camera) const {
    return correction_at(stamp) * T_odom_camera;
  }
  /// Every pose of `odometry` corrected (same stamps): the optimised trajectory in the world frame.
  Trajectory correct(const Trajectory& odometry) const;

 private:
  std::vector<NodeCorrection> nodes_;
  std::vector<Pose> corrections_;
  std::vector<double> segment_starts_;
};

}  // namespace mm::pipeline
