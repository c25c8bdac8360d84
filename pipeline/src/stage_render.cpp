// Stage "render" (stages.h): consistency images and overviews of the map before and after.

#include "multimesh/deform/merge.h"
#include "multimesh/pipeline/stages.h"
#include "renders.h"

namespace mm::pipeline {
namespace {

/// The world frame is the first robot's odometry frame: its up is the cameras' mean up (-y of an
/// optical frame), which holds for robots that look roughly level.
Eigen::Vector3d mean_camera_up(const std::vector<RobotCorrection>& corrections) {
  Eigen::Vector3d up = Eigen::Vector3d::Zero();
  for (const RobotCorrection& c : corrections) {
    for (const StampedPose& p : c.frames_corrected.poses()) up -= p.pose.rotation().col(1);
  }
  return up.norm() < 1e-9 ? Eigen::Vector3d::UnitZ() : up.normalized();
}

/// `mesh` with each vertex in its robot's colour (deform::robot_color of robot_ids).
TriangleMesh colored_by_robot(const TriangleMesh& mesh) {
  TriangleMesh out = mesh;
  out.colors.resize(mesh.num_vertices());
  for (std::size_t v = 0; v < mesh.num_vertices(); ++v) {
    out.colors[v] = deform::robot_color(v < mesh.robot_ids.size() ? mesh.robot_ids[v] : 0);
  }
  return out;
}

}  // namespace

RenderResult render_run(const RunInputs& inputs, const std::vector<RobotMap>& maps,
                        const std::vector<RobotCorrection>& corrections, const TriangleMesh& merged,
                        const RenderConfig& config, const std::filesystem::path& out) {
  const std::vector<TriangleMesh> before_meshes = meshes_before_correction(maps, corrections);
  std::map<std::string, Trajectory> poses_before, poses_after;
  std::vector<RobotRecording> recordings;
  for (std::size_t r = 0; r < inputs.robots.size(); ++r) {
    const RobotInput& robot = inputs.robots[r];
    std::vector<StampedPose> placed;
    for (const StampedPose& p : robot.frames_odometry.poses()) {
      placed.push_back({p.timestamp, corrections[r].T_world_odom * p.pose});
    }
    poses_before[robot.recording.id] = Trajectory(std::move(placed));
    poses_after[robot.recording.id] = corrections[r].frames_corrected;
    recordings.push_back(robot.recording);
  }
  RenderResult result;
  result.consistency = render_consistency(recordings, merge_meshes(before_meshes), poses_before,
                                          merged, poses_after, config, out);
  const TriangleMesh before_by_robot = merge_meshes(before_meshes, true);
  const TriangleMesh after_by_robot = colored_by_robot(merged);
  result.overviews = render_overviews({{"after_by_robot", &after_by_robot},
                                       {"before_by_robot", &before_by_robot},
                                       {"after_color", &merged}},
                                      mean_camera_up(corrections), config, out);
  return result;
}

}  // namespace mm::pipeline
