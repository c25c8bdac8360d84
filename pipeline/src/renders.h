#pragma once
// Private to the pipeline: consistency images (the map before and after correction, rendered from
// each robot's poses beside what its sensor recorded) and overview pictures coloured by robot.

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "multimesh/data/dataset.h"
#include "multimesh/data/mesh.h"
#include "multimesh/data/trajectory.h"
#include "multimesh/pipeline/config.h"
#include "multimesh/pipeline/stages.h"
#include "multimesh/render/picture_labels.h"

namespace mm::pipeline {

/// Robots that share one map before and one after correction: the robots of the merged map, or a
/// robot left out of it with its own maps (in its own frame).
struct ConsistencyGroup {
  std::vector<RobotRecording> robots;
  const TriangleMesh* map_before = nullptr;
  const TriangleMesh* map_after = nullptr;
  /// Optional: the group's recordings fused again at the optimised poses (--reintegrate), seen
  /// from the same poses as map_after, so that the merge is measured by what re-fusing reaches.
  const TriangleMesh* map_reintegrated = nullptr;
};

/// For every robot of every group, every config.stats_every-th depth frame: its group's map before
/// correction seen from the frame's pose before correction, and after (and the reintegrated map,
/// where there is one) from after; residual statistics pooled, and config.images_per_robot images
/// (before above after above reintegrated) written to out/consistency/.
ConsistencyFigures render_consistency(const std::vector<ConsistencyGroup>& groups,
                                      const std::map<std::string, Trajectory>& poses_before,
                                      const std::map<std::string, Trajectory>& poses_after,
                                      const RenderConfig& config, const std::filesystem::path& out);

/// A mesh to picture: its file name stem, the title drawn into its pictures, the legend of its
/// colours (empty when they are the recorded ones) and, optionally, colours per vertex to draw it
/// in instead of its own.
struct OverviewMesh {
  std::string name;
  std::string title;
  const TriangleMesh* mesh = nullptr;
  std::vector<render::LegendEntry> legend;
  const std::vector<Rgb8>* colors = nullptr;
};

/// Top-down and orbit pictures of each mesh into out/overviews/<name>_top.png and
/// <name>_orbit<i>.png, every mesh from the views that frame the first one, each with its title
/// (and the view's name) and legend drawn in; entries of the same mesh share one upload. The
/// top-down pictures of the first two meshes also side by side, the second on the left:
/// <second>_vs_<first>_top.png. Returns the paths written, relative to `out`.
std::vector<std::string> render_overviews(const std::vector<OverviewMesh>& meshes,
                                          const Eigen::Vector3d& up, const RenderConfig& config,
                                          const std::filesystem::path& out);

}  // namespace mm::pipeline
