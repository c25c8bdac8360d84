// Stage "render" (stages.h): consistency images and overviews of the map before and after.

#include <tbb/global_control.h>

#include <cstdint>
#include <future>

#include "multimesh/deform/merge.h"
#include "multimesh/pipeline/stages.h"
#include "renders.h"

namespace mm::pipeline {
namespace {

/// The world frame is the first robot's odometry frame: its up is the cameras' mean up (-y of an
/// optical frame), which holds for robots that look roughly level.
Eigen::Vector3d mean_camera_up(const std::vector<RobotCorrection>& corrections,
                               const std::vector<std::size_t>& robots) {
  Eigen::Vector3d up = Eigen::Vector3d::Zero();
  for (std::size_t r : robots) {
    for (const StampedPose& p : corrections[r].frames_corrected.poses()) {
      up -= p.pose.rotation().col(1);
    }
  }
  return up.norm() < 1e-9 ? Eigen::Vector3d::UnitZ() : up.normalized();
}

/// Each vertex of `mesh` in its robot's colour (deform::robot_color of robot_ids).
std::vector<Rgb8> colors_by_robot(const TriangleMesh& mesh) {
  std::vector<Rgb8> colors(mesh.num_vertices());
  for (std::size_t v = 0; v < mesh.num_vertices(); ++v) {
    colors[v] = deform::robot_color(v < mesh.robot_ids.size() ? mesh.robot_ids[v] : 0);
  }
  return colors;
}

/// "robot <id>" in the colour color_by_robot gives it, for each robot of a map.
std::vector<render::LegendEntry> robot_legend(const RunInputs& inputs,
                                              const std::vector<std::size_t>& robots) {
  std::vector<render::LegendEntry> legend;
  for (std::size_t r : robots) {
    legend.push_back({"robot " + inputs.robots[r].recording.id, deform::robot_color(r)});
  }
  return legend;
}

}  // namespace

RenderResult render_run(const RunInputs& inputs, std::vector<TriangleMesh> uncorrected,
                        const std::vector<RobotCorrection>& corrections, const MergedMaps& merged,
                        const TriangleMesh* reintegrated, const RenderConfig& config,
                        const std::filesystem::path& out) {
  std::vector<TriangleMesh> before_meshes =
      meshes_before_correction(std::move(uncorrected), corrections);
  std::map<std::string, Trajectory> poses_before, poses_after;
  for (std::size_t r = 0; r < inputs.robots.size(); ++r) {
    const RobotInput& robot = inputs.robots[r];
    std::vector<StampedPose> posed;
    for (const StampedPose& p : robot.frames_odometry.poses()) {
      posed.push_back({p.timestamp, corrections[r].T_world_odom * p.pose});
    }
    poses_before[robot.recording.id] = Trajectory(std::move(posed));
    poses_after[robot.recording.id] = corrections[r].frames_corrected;
  }
  // Each group's robots see its merged map; a robot in no group sees only its own maps, in its
  // own frame (seen from there another group's map would be misplaced by the frame it never got).
  // A robot's before mesh is in one group or on its own, so a group's meshes are moved into its
  // map and freed as they are merged.
  std::vector<TriangleMesh> group_before(merged.groups.size());
  std::vector<ConsistencyGroup> groups;
  for (std::size_t g = 0; g < merged.groups.size(); ++g) {
    std::vector<TriangleMesh> robots_before;
    ConsistencyGroup group;
    for (std::size_t r : merged.groups[g]) {
      robots_before.push_back(std::move(before_meshes[r]));
      group.robots.push_back(inputs.robots[r].recording);
    }
    group_before[g] = merge_meshes(std::move(robots_before));
    // merge_meshes numbers the robots by their place in the group; the after map by robot index.
    for (std::uint16_t& id : group_before[g].robot_ids) {
      id = static_cast<std::uint16_t>(merged.groups[g][id]);
    }
    group.map_before = &group_before[g];
    group.map_after = &merged.meshes[g];
    if (g == 0) group.map_reintegrated = reintegrated;
    groups.push_back(std::move(group));
  }
  for (std::size_t r = 0; r < inputs.robots.size(); ++r) {
    if (merged.group_of(r)) continue;
    groups.push_back({{inputs.robots[r].recording}, &before_meshes[r], &merged.lone.at(r)});
  }
  RenderResult result;
  if (merged.groups.empty()) {
    result.consistency = render_consistency(groups, poses_before, poses_after, config, out);
    return result;
  }
  // The overviews draw the first group's maps in the robots' colours too: colours handed to the
  // rasteriser beside the mesh, so that neither map is copied to be recoloured.
  const std::vector<Rgb8> after_by_robot = colors_by_robot(merged.meshes[0]);
  const std::vector<Rgb8> before_by_robot = colors_by_robot(group_before[0]);
  const std::vector<render::LegendEntry> legend = robot_legend(inputs, merged.groups[0]);
  const std::vector<OverviewMesh> overview_meshes = {
      {"after_by_robot", "Map after correction, by robot", &merged.meshes[0], legend,
       &after_by_robot},
      {"before_by_robot", "Map before correction, by robot", &group_before[0], legend,
       &before_by_robot},
      {"after_color", "Map after correction, recorded colours", &merged.meshes[0], {}}};
  const Eigen::Vector3d up = mean_camera_up(corrections, merged.groups[0]);
  const auto draw_overviews = [&] { return render_overviews(overview_meshes, up, config, out); };
  // llvmpipe sets up the triangles of a draw on one thread: with more than one core the overviews
  // are drawn beside the consistency pass, whose frames keep the pool busy. Both only read the
  // maps, and their files are the same either way.
  const bool beside =
      tbb::global_control::active_value(tbb::global_control::max_allowed_parallelism) > 1;
  std::future<std::vector<std::string>> overviews;
  if (beside) overviews = std::async(std::launch::async, draw_overviews);
  result.consistency = render_consistency(groups, poses_before, poses_after, config, out);
  result.overviews = beside ? overviews.get() : draw_overviews();
  return result;
}

}  // namespace mm::pipeline
