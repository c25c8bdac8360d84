// Per-robot stages (stages.h): the odometry-frame map, its correction, and the maps made of them.

#include <spdlog/spdlog.h>

#include "multimesh/deform/merge.h"
#include "multimesh/pipeline/stages.h"
#include "multimesh/pipeline/trajectory_correction.h"

namespace mm::pipeline {

RobotMap map_robot(const RobotInput& robot, const PipelineConfig& config) {
  return robot_map(robot, fuse_odometry_map(robot, config), config);
}

FusedMap fuse_odometry_map(const RobotInput& robot, const PipelineConfig& config,
                           const std::filesystem::path& submap_folder, RidingFusion* rider) {
  return fuse_robot(robot.recording, robot.odometry, config.fusion,
                    "fusion " + robot.recording.id + " (odometry)", robot.segment_starts,
                    submap_folder, rider);
}

RobotMap robot_map(const RobotInput& robot, FusedMap fused, const PipelineConfig& config) {
  const std::string& id = robot.recording.id;
  RobotMap map;
  map.fused = std::move(fused);
  map.keyframe_stamps = choose_keyframes(robot.odometry, map.fused.fused_stamps, config.keyframes);
  spdlog::info(
      "robot {}: {} frames fused, {} skipped, {} sub-maps, {} keyframes, mesh {} triangles", id,
      map.fused.frames.fused, map.fused.frames.skipped(), map.fused.submaps.size(),
      map.keyframe_stamps.size(), triangle_count(map.fused));
  return map;
}

RobotCorrection correct_robot(const RobotInput& robot, const RobotMap& map,
                              const BackEndResult& back_end, const PipelineConfig& config) {
  const std::string& id = robot.recording.id;
  RobotCorrection out;
  out.T_world_odom = back_end.alignment.T_world_odom.at(id);
  std::vector<NodeCorrection> nodes;
  std::vector<deform::Keyframe> keyframes;
  for (const GraphNode& n : back_end.built.nodes.at(id)) {
    const Pose& optimised = back_end.pgo.graph.vertices.at(n.key);
    nodes.push_back({n.stamp, n.T_odom_camera, optimised});
    if (n.keyframe) keyframes.push_back({n.stamp, n.T_odom_camera, optimised});
  }
  out.frames_corrected =
      TrajectoryCorrection(std::move(nodes), robot.segment_starts).correct(robot.frames_odometry);
  deform::DeformationOptions deformation = config.deformation;
  deformation.num_threads = config.threads;
  out.deformation = deform_submaps(map.fused, keyframes, robot.recording.camera, deformation);
  return out;
}

TriangleMesh merge_meshes(const std::vector<TriangleMesh>& meshes, bool color_by_robot) {
  deform::MergeOptions options;
  options.color_by_robot = color_by_robot;
  return deform::merge_robot_meshes(meshes, options);
}

TriangleMesh merge_meshes(std::vector<TriangleMesh>&& meshes, bool color_by_robot) {
  deform::MergeOptions options;
  options.color_by_robot = color_by_robot;
  return deform::merge_robot_meshes(std::move(meshes), options);
}

std::vector<TriangleMesh> meshes_before_correction(
    std::vector<TriangleMesh> uncorrected, const std::vector<RobotCorrection>& corrections) {
  std::vector<TriangleMesh> placed;
  for (std::size_t r = 0; r < uncorrected.size(); ++r) {
    placed.push_back(transformed(std::move(uncorrected[r]), corrections[r].T_world_odom));
  }
  return placed;
}

}  // namespace mm::pipeline
