// Stage "merge" (stages.h): every robot's corrected sub-maps fused into one TSDF and meshed once,
// so that the overlapping copies of a surface (one per sub-map that saw it) become one sheet.

#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <unordered_map>

#include "multimesh/data/progress.h"
#include "multimesh/meshing/marching_cubes.h"
#include "multimesh/pipeline/stages.h"
#include "multimesh/render/ray_caster.h"
#include "multimesh/tsdf/tsdf_volume.h"

namespace mm::pipeline {
namespace {

/// Fusion's TSDF options at the merged map's voxel size, truncation scaled with it.
tsdf::TsdfOptions merged_tsdf_options(const PipelineConfig& config) {
  tsdf::TsdfOptions options = config.fusion.tsdf;
  if (config.merge.voxel_size > 0) {
    options.truncation *= config.merge.voxel_size / options.voxel_size;
    options.voxel_size = config.merge.voxel_size;
  }
  return options;
}

/// The optimised poses of one in `every` of the frames in the sub-map's time span: the places the
/// sub-map's surface was seen from, now where the optimisation put them.
std::vector<Pose> submap_views(const Trajectory& corrected, const Submap& submap,
                               std::size_t every) {
  std::vector<Pose> views;
  std::size_t in_span = 0;
  for (const StampedPose& p : corrected.poses()) {
    if (p.timestamp < submap.first_stamp || p.timestamp > submap.last_stamp) continue;
    if (in_span++ % every == 0) views.push_back(p.pose);
  }
  return views;
}

std::size_t count_views(const std::vector<RobotMap>& maps,
                        const std::vector<RobotCorrection>& corrections,
                        const std::vector<std::size_t>& robots, std::size_t every) {
  std::size_t views = 0;
  for (std::size_t r : robots) {
    for (const Submap& s : maps[r].fused.submaps) {
      if (s.end_vertex > s.first_vertex) {
        views += submap_views(corrections[r].frames_corrected, s, every).size();
      }
    }
  }
  return views;
}

/// Renders each of the robot's deformed sub-maps alone (so that no other sub-map hides it) from
/// its views, and fuses depth and colour into `volume`.
void fuse_robot_submaps(const RobotRecording& recording, const RobotMap& map,
                        const RobotCorrection& correction, std::size_t every,
                        tsdf::TsdfVolume& volume, Progress& progress) {
  const TriangleMesh& deformed = correction.deformed.mesh;
  for (const Submap& s : map.fused.submaps) {
    if (s.end_vertex == s.first_vertex) continue;
    const render::RayCaster caster(submap_mesh(deformed, s));
    for (const Pose& pose : submap_views(correction.frames_corrected, s, every)) {
      const render::RenderedView view = caster.render(recording.camera, pose);
      volume.integrate(view.depth, deformed.has_colors() ? &view.color : nullptr, recording.camera,
                       pose);
      progress.advance();
    }
  }
}

/// Integer cell of a point on a grid of side `cell`, packed into one key (21 bits an axis, which
/// spans 20 km at 1 cm).
std::uint64_t cell_key(const Eigen::Vector3f& p, double cell, const Eigen::Vector3i& offset) {
  std::uint64_t key = 0;
  for (int a = 0; a < 3; ++a) {
    const auto i = static_cast<std::int64_t>(std::floor(p[a] / cell)) + offset[a];
    key = (key << 21) | (static_cast<std::uint64_t>(i) & ((1u << 21) - 1));
  }
  return key;
}

/// Per vertex of `merged`, the robot (index into `robots`) with the most corrected vertices in
/// its cell, or in the 27 cells around it if its own holds none; ties go to the lower index. A
/// vertex count stands for how much of the surface each robot observed there: every robot's mesh
/// comes from the same voxel size.
std::vector<std::uint16_t> majority_robot_ids(const TriangleMesh& merged,
                                              const std::vector<const TriangleMesh*>& robots,
                                              double cell) {
  const std::size_t n = robots.size();
  std::unordered_map<std::uint64_t, std::size_t> cells;  // cell -> offset into counts
  std::vector<std::uint32_t> counts;
  for (std::size_t r = 0; r < n; ++r) {
    for (const Eigen::Vector3f& v : robots[r]->vertices) {
      const auto [it, added] = cells.try_emplace(cell_key(v, cell, {0, 0, 0}), counts.size());
      if (added) counts.resize(counts.size() + n, 0);
      ++counts[it->second + r];
    }
  }
  std::vector<std::uint16_t> ids(merged.num_vertices(), 0);
  std::vector<std::uint32_t> votes(n);
  for (std::size_t v = 0; v < merged.num_vertices(); ++v) {
    std::fill(votes.begin(), votes.end(), 0);
    const auto add = [&](const Eigen::Vector3i& offset) {
      const auto it = cells.find(cell_key(merged.vertices[v], cell, offset));
      if (it == cells.end()) return false;
      for (std::size_t r = 0; r < n; ++r) votes[r] += counts[it->second + r];
      return true;
    };
    if (!add({0, 0, 0})) {
      for (int x = -1; x <= 1; ++x)
        for (int y = -1; y <= 1; ++y)
          for (int z = -1; z <= 1; ++z) add({x, y, z});
    }
    ids[v] =
        static_cast<std::uint16_t>(std::max_element(votes.begin(), votes.end()) - votes.begin());
  }
  return ids;
}

}  // namespace

TriangleMesh merge_corrected_maps(const RunInputs& inputs, const std::vector<RobotMap>& maps,
                                  const std::vector<RobotCorrection>& corrections,
                                  const std::vector<std::size_t>& robots,
                                  const PipelineConfig& config) {
  const tsdf::TsdfOptions options = merged_tsdf_options(config);
  tsdf::TsdfVolume volume(options);
  const std::size_t every = config.merge.view_every;
  {
    Progress progress("merge", count_views(maps, corrections, robots, every), "views");
    for (std::size_t r : robots) {
      fuse_robot_submaps(inputs.robots[r].recording, maps[r], corrections[r], every, volume,
                         progress);
    }
    progress.finish();
  }
  meshing::MeshingOptions meshing_options;
  meshing_options.min_weight = static_cast<float>(config.fusion.min_weight);
  meshing_options.colors = options.integrate_color;
  TriangleMesh merged = meshing::extract_mesh(volume, meshing_options);
  // Robots outside `robots` vote with nothing: their ids stay the indices of inputs.robots.
  const TriangleMesh none;
  std::vector<const TriangleMesh*> robot_meshes(inputs.robots.size(), &none);
  for (std::size_t r : robots) robot_meshes[r] = &corrections[r].deformed.mesh;
  merged.robot_ids = majority_robot_ids(merged, robot_meshes, options.voxel_size);
  spdlog::info("merged map: {} triangles from {} robots at {} m voxels", merged.num_triangles(),
               robots.size(), options.voxel_size);
  return merged;
}

std::optional<std::size_t> MergedMaps::group_of(std::size_t r) const {
  for (std::size_t g = 0; g < groups.size(); ++g) {
    if (std::find(groups[g].begin(), groups[g].end(), r) != groups[g].end()) return g;
  }
  return std::nullopt;
}

}  // namespace mm::pipeline
