// Stage "merge" (stages.h): every robot's corrected sub-maps fused into one TSDF and meshed once,
// so that the overlapping copies of a surface (one per sub-map that saw it) become one sheet.

#include <spdlog/spdlog.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <unordered_map>

#include "multimesh/data/progress.h"
#include "multimesh/meshing/marching_cubes.h"
#include "multimesh/pipeline/stages.h"
#include "multimesh/render/ray_caster.h"
#include "multimesh/tsdf/tsdf_volume.h"

namespace mm::pipeline {
namespace {

/// Fusion's TSDF options at the merged map's voxel size, truncation scaled with it, and without
/// the bound of the band behind the surface: a sub-map rendered alone ends where the sub-map
/// was cut, not where its surface ends, and a band cut at those borders keeps the overlapping
/// copies of a surface from averaging into one sheet there.
tsdf::TsdfOptions merged_tsdf_options(const PipelineConfig& config) {
  tsdf::TsdfOptions options = config.fusion.tsdf;
  options.bound_behind_band = false;
  if (config.merge.voxel_size > 0) {
    options.truncation *= config.merge.voxel_size / options.voxel_size;
    options.voxel_size = config.merge.voxel_size;
  }
  return options;
}

/// The merged map's options at the coarser voxel of the maps before correction
/// (MergeConfig::before_voxel_size), truncation scaled with it.
tsdf::TsdfOptions before_tsdf_options(const PipelineConfig& config) {
  tsdf::TsdfOptions options = merged_tsdf_options(config);
  const double voxel =
      config.merge.before_voxel_size > 0 ? config.merge.before_voxel_size : 2 * options.voxel_size;
  options.truncation *= voxel / options.voxel_size;
  options.voxel_size = voxel;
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

/// One robot's sub-maps, each rendered alone from its views, to be fused into one TSDF: as they
/// lie in the odometry frame (seen from the odometry poses), or moved by the correction (seen
/// from the optimised ones).
struct RobotSubmaps {
  const RobotRecording* recording = nullptr;
  const FusedMap* fused = nullptr;
  const Trajectory* poses = nullptr;               ///< where each sub-map is seen from
  const SubmapDeformation* deformation = nullptr;  ///< no graphs: the sub-maps as fused
  std::size_t robot = 0;                           ///< index into inputs.robots
};

std::size_t count_views(const std::vector<RobotSubmaps>& robots, std::size_t every) {
  std::size_t views = 0;
  for (const RobotSubmaps& r : robots) {
    for (const Submap& s : r.fused->submaps) {
      if (s.end_vertex > s.first_vertex) views += submap_views(*r.poses, s, every).size();
    }
  }
  return views;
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

/// Per cell of a grid, how many vertices of each robot's corrected sub-maps lie in it: a vertex
/// count stands for how much of the surface each robot observed there (every robot's mesh comes
/// from the same voxel size). Counted sub-map by sub-map, so that no robot's mesh is held whole.
class RobotVotes {
 public:
  RobotVotes(std::size_t robots, double cell) : robots_(robots), cell_(cell) {}

  void add(std::size_t robot, const std::vector<Eigen::Vector3f>& vertices) {
    if (!vertices.empty()) first_voter_ = std::min(first_voter_, robot);
    for (const Eigen::Vector3f& v : vertices) {
      const auto [it, added] = cells_.try_emplace(cell_key(v, cell_, {0, 0, 0}), counts_.size());
      if (added) counts_.resize(counts_.size() + robots_, 0);
      ++counts_[it->second + robot];
    }
  }

  /// Per vertex of `merged`, the robot with the most votes in its cell, or in the 27 cells around
  /// it if its own holds none, or else the lowest robot that voted; ties go to the lower index.
  std::vector<std::uint16_t> majority(const TriangleMesh& merged) const {
    std::vector<std::uint16_t> ids(merged.num_vertices(), 0);
    const std::size_t fallback = first_voter_ < robots_ ? first_voter_ : 0;
    std::vector<std::uint32_t> votes(robots_);
    for (std::size_t v = 0; v < merged.num_vertices(); ++v) {
      std::fill(votes.begin(), votes.end(), 0);
      const auto add = [&](const Eigen::Vector3i& offset) {
        const auto it = cells_.find(cell_key(merged.vertices[v], cell_, offset));
        if (it == cells_.end()) return false;
        for (std::size_t r = 0; r < robots_; ++r) votes[r] += counts_[it->second + r];
        return true;
      };
      if (!add({0, 0, 0})) {
        for (int x = -1; x <= 1; ++x)
          for (int y = -1; y <= 1; ++y)
            for (int z = -1; z <= 1; ++z) add({x, y, z});
      }
      const auto most = std::max_element(votes.begin(), votes.end());
      // No corrected vertex in any of the 27 cells (the merge's surface can pass a few voxels
      // from every sub-map's): the lowest robot that voted at all, so that the id is one of the
      // merged robots.
      ids[v] = static_cast<std::uint16_t>(*most > 0 ? std::size_t(most - votes.begin()) : fallback);
    }
    return ids;
  }

 private:
  std::size_t robots_;
  std::size_t first_voter_ = std::numeric_limits<std::size_t>::max();
  double cell_;
  std::unordered_map<std::uint64_t, std::size_t> cells_;  // cell -> offset into counts_
  std::vector<std::uint32_t> counts_;
};

/// Renders each sub-map of `robots` alone (so that no other sub-map hides it) from one in `every`
/// of its views, fuses depth and colour into one TSDF of `options` and meshes it once. Each
/// sub-map's mesh is made (and moved) only while it is rendered. With `votes`, every sub-map's
/// vertices are counted for their robot as well.
TriangleMesh fuse_submaps(const std::vector<RobotSubmaps>& robots, const tsdf::TsdfOptions& options,
                          const PipelineConfig& config, const std::string& label,
                          RobotVotes* votes) {
  tsdf::TsdfVolume volume(options);
  const std::size_t every = config.merge.view_every;
  Progress progress(label, count_views(robots, every), "views");
  for (const RobotSubmaps& r : robots) {
    const FusedMap& fused = *r.fused;
    for (std::size_t k = 0; k < fused.submaps.size(); ++k) {
      const Submap& s = fused.submaps[k];
      if (s.end_vertex == s.first_vertex) continue;
      const TriangleMesh piece = deformed_submap(fused, *r.deformation, k);
      if (votes) votes->add(r.robot, piece.vertices);
      const render::RayCaster caster(piece, render::SceneUse::kFewViews);
      for (const Pose& pose : submap_views(*r.poses, s, every)) {
        const render::RenderedView view = caster.render(r.recording->camera, pose);
        volume.integrate(view.depth, piece.has_colors() ? &view.color : nullptr,
                         r.recording->camera, pose);
        progress.advance();
      }
    }
  }
  progress.finish();
  meshing::MeshingOptions meshing_options;
  meshing_options.min_weight = static_cast<float>(config.fusion.min_weight);
  meshing_options.colors = options.integrate_color;
  return meshing::extract_mesh(volume, meshing_options);
}

}  // namespace

TriangleMesh merge_corrected_maps(const RunInputs& inputs, const std::vector<RobotMap>& maps,
                                  const std::vector<RobotCorrection>& corrections,
                                  const std::vector<std::size_t>& robots,
                                  const PipelineConfig& config) {
  const tsdf::TsdfOptions options = merged_tsdf_options(config);
  std::vector<RobotSubmaps> submaps;
  for (std::size_t r : robots) {
    submaps.push_back({&inputs.robots[r].recording, &maps[r].fused,
                       &corrections[r].frames_corrected, &corrections[r].deformation, r});
  }
  // Robots outside `robots` vote with nothing: the ids stay the indices of inputs.robots.
  RobotVotes votes(inputs.robots.size(), options.voxel_size);
  TriangleMesh merged = fuse_submaps(submaps, options, config, "merge", &votes);
  merged.robot_ids = votes.majority(merged);
  spdlog::info("merged map: {} triangles from {} robots at {} m voxels", merged.num_triangles(),
               robots.size(), options.voxel_size);
  return merged;
}

TriangleMesh uncorrected_map(const RobotInput& robot, const RobotMap& map,
                             const PipelineConfig& config) {
  static const SubmapDeformation as_fused;
  const std::vector<RobotSubmaps> submaps = {
      {&robot.recording, &map.fused, &robot.frames_odometry, &as_fused, 0}};
  TriangleMesh uncorrected =
      fuse_submaps(submaps, before_tsdf_options(config), config,
                   "map " + robot.recording.id + " before correction", nullptr);
  spdlog::info("robot {}: map before correction {} triangles at {} m voxels", robot.recording.id,
               uncorrected.num_triangles(), before_tsdf_options(config).voxel_size);
  return uncorrected;
}

std::optional<std::size_t> MergedMaps::group_of(std::size_t r) const {
  for (std::size_t g = 0; g < groups.size(); ++g) {
    if (std::find(groups[g].begin(), groups[g].end(), r) != groups[g].end()) return g;
  }
  return std::nullopt;
}

}  // namespace mm::pipeline
