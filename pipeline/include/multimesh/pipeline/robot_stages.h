#pragma once
// The stages of one robot, each a function of that robot's data alone (robots meet only in the
// back end), so that one process per robot would give the same result: fusion and meshing in a
// chosen trajectory's frame, keyframe choice, and deformation onto the optimised trajectory.

#include <cstddef>
#include <string>
#include <vector>

#include "multimesh/data/dataset.h"
#include "multimesh/data/mesh.h"
#include "multimesh/data/trajectory.h"
#include "multimesh/deform/deformation_graph.h"
#include "multimesh/pipeline/config.h"

namespace mm::pipeline {

struct FusedMap {
  TriangleMesh mesh;
  std::vector<double> fused_stamps;  ///< depth stamps of the frames fused, in order
  std::size_t frames_skipped = 0;    ///< visited frames with no pose
  std::size_t active_voxels = 0;
  std::size_t memory_bytes = 0;
  double integrate_seconds = 0;
  double mesh_seconds = 0;
};

/// Fuses the robot's depth frames (config.every, config.max_frames) at the poses of `poses` (the
/// reader interpolates them at each depth stamp) into a TSDF and meshes it with marching cubes.
/// `label` names the run in the progress line ("fusion a (odometry)").
FusedMap fuse_robot(const RobotRecording& robot, const Trajectory& poses,
                    const FusionConfig& config, const std::string& label);

/// The trajectory's poses at every depth stamp of the robot's depth.txt where it has one.
Trajectory poses_at_depth_stamps(const RobotRecording& robot, const Trajectory& trajectory);

/// The stamps (among `fused_stamps`) chosen as keyframes on the odometry poses there.
std::vector<double> choose_keyframes(const Trajectory& odometry,
                                     const std::vector<double>& fused_stamps,
                                     const deform::KeyframeSelection& selection);

struct DeformedMap {
  TriangleMesh mesh;
  deform::DeformationStats stats;
  double seconds = 0;  ///< build + optimise + deform
};
/// Moves the robot's odometry-frame mesh onto the optimised keyframe poses (seed eq. 11-13).
DeformedMap deform_robot(const TriangleMesh& mesh_odometry,
                         const std::vector<deform::Keyframe>& keyframes,
                         const PinholeCamera& camera, const deform::DeformationOptions& options);

}  // namespace mm::pipeline
