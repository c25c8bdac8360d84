#include "renders.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdio>
#include <functional>
#include <numeric>
#include <optional>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/progress.h"
#include "multimesh/render/consistency.h"
#include "multimesh/render/consistency_pass.h"
#include "multimesh/render/rasterizer.h"
#include "multimesh/render/ray_caster.h"

namespace mm::pipeline {
namespace fs = std::filesystem;
namespace {

// The report's histograms: 0 to 10 cm in 2 mm bins (40 of the pooled histogram's) and beyond,
// fine enough to show a sensor's noise and wide enough for the misplaced surfaces drift leaves.
constexpr std::size_t kReportBinsFine = 40;
constexpr std::size_t kReportBins = 50;

ResidualFigures figures_of(const render::ResidualHistogram& residuals) {
  const render::DepthResidualStats s = residuals.stats();
  ResidualFigures f;
  f.pixels = s.both_valid;
  f.median_abs_residual_m = s.median_abs_residual_m;
  f.inlier_ratio_3cm = s.inlier_ratio;
  f.histogram_bin_m = kReportBinsFine * render::ResidualHistogram::kBinWidthM;
  f.histogram = residuals.coarse_counts(kReportBinsFine, kReportBins);
  return f;
}

ColorImage side_by_side(const ColorImage& left, const ColorImage& right) {
  ColorImage out(left.width + right.width, std::max(left.height, right.height));
  for (int v = 0; v < left.height; ++v)
    for (int u = 0; u < left.width; ++u)
      for (int c = 0; c < 3; ++c) out.at(u, v, c) = left.at(u, v, c);
  for (int v = 0; v < right.height; ++v)
    for (int u = 0; u < right.width; ++u)
      for (int c = 0; c < 3; ++c) out.at(left.width + u, v, c) = right.at(u, v, c);
  return out;
}

}  // namespace

ConsistencyFigures render_consistency(const std::vector<ConsistencyGroup>& groups,
                                      const std::map<std::string, Trajectory>& poses_before,
                                      const std::map<std::string, Trajectory>& poses_after,
                                      const RenderConfig& config, const fs::path& out) {
  ConsistencyFigures figures;
  std::error_code ec;
  fs::create_directories(out / "consistency", ec);
  if (ec) throw OutputError(out / "consistency", "cannot create the folder: " + ec.message());
  render::ConsistencyPassOptions options;
  options.every = config.stats_every;
  options.pictures = config.images_per_robot;
  render::ResidualHistogram all_before, all_after, all_reintegrated, after_reintegrated_robots;
  for (const ConsistencyGroup& group : groups) {
    // Each map is seen from about 10 % of its robots' frames: built for few views.
    const render::RayCaster before(*group.map_before, render::SceneUse::kFewViews);
    const render::RayCaster after(*group.map_after, render::SceneUse::kFewViews);
    std::optional<render::RayCaster> reintegrated;
    if (group.map_reintegrated) {
      reintegrated.emplace(*group.map_reintegrated, render::SceneUse::kFewViews);
    }
    for (const RobotRecording& robot : group.robots) {
      std::vector<render::ConsistencyView> views = {
          {"before correction", &before, &poses_before.at(robot.id)},
          {"after correction", &after, &poses_after.at(robot.id)}};
      if (reintegrated) {
        views.push_back(
            {"reintegrated at the optimised poses", &*reintegrated, &poses_after.at(robot.id)});
      }
      render::ConsistencyPassResult pass = render::consistency_pass(
          robot, views, options, [&](const Frame& frame, const ColorImage& picture) {
            char name[96];
            std::snprintf(name, sizeof name, "consistency/%s_%06zu.png", robot.id.c_str(),
                          frame.index);
            write_color_png(out / name, picture);
            figures.images.push_back(name);
          });
      all_before.add(pass.residuals[0]);
      all_after.add(pass.residuals[1]);
      figures.before[robot.id] = figures_of(pass.residuals[0]);
      figures.after[robot.id] = figures_of(pass.residuals[1]);
      if (reintegrated) {
        after_reintegrated_robots.add(pass.residuals[1]);
        all_reintegrated.add(pass.residuals[2]);
        figures.reintegrated[robot.id] = figures_of(pass.residuals[2]);
      }
    }
  }
  figures.before_all = figures_of(all_before);
  figures.after_all = figures_of(all_after);
  if (!figures.reintegrated.empty()) {
    figures.reintegrated_all = figures_of(all_reintegrated);
    figures.after_reintegrated_robots = figures_of(after_reintegrated_robots);
  }
  return figures;
}

std::vector<std::string> render_overviews(const std::vector<OverviewMesh>& meshes,
                                          const Eigen::Vector3d& up, const RenderConfig& config,
                                          const fs::path& out) {
  std::vector<std::string> written;
  std::error_code ec;
  fs::create_directories(out / "overviews", ec);
  if (ec) throw OutputError(out / "overviews", "cannot create the folder: " + ec.message());
  if (meshes.empty()) return written;
  // One set of views for all meshes (from the first), so that before and after compare in place.
  const TriangleMesh& reference = *meshes.front().mesh;
  if (reference.triangles.empty()) return written;
  std::vector<render::OverviewView> views = {
      render::top_down_view(reference, config.overview_width, config.overview_height, up)};
  for (const auto& v : render::orbit_views(reference, config.overview_width, config.overview_height,
                                           config.overview_views, 50.0, up)) {
    views.push_back(v);
  }
  std::vector<std::vector<ColorImage>> pictures(meshes.size());
  std::vector<std::vector<std::string>> names(meshes.size());
  render::RasterOptions raster_options;
  raster_options.cull_back_faces = true;  // a room seen from outside shows its inside
  // Entries of one mesh in other colours are drawn one after the other from one upload, recoloured.
  std::vector<std::size_t> order(meshes.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    return std::less<const TriangleMesh*>()(meshes[a].mesh, meshes[b].mesh);
  });
  std::optional<render::Rasterizer> rasterizer;
  const TriangleMesh* uploaded = nullptr;
  const std::vector<Rgb8>* uploaded_colors = nullptr;
  Progress progress("render overviews", meshes.size() * views.size(), "views");
  for (std::size_t m : order) {
    if (meshes[m].mesh->triangles.empty()) continue;
    if (meshes[m].mesh != uploaded) {
      rasterizer.reset();  // one mesh in the GL's memory at a time
      rasterizer.emplace(*meshes[m].mesh, raster_options);
      uploaded = meshes[m].mesh;
      uploaded_colors = &uploaded->colors;
    }
    const std::vector<Rgb8>* colors = meshes[m].colors ? meshes[m].colors : &uploaded->colors;
    if (colors != uploaded_colors) rasterizer->set_colors(*colors);
    uploaded_colors = colors;
    for (std::size_t v = 0; v < views.size(); ++v) {
      pictures[m].push_back(rasterizer->render(views[v].camera, views[v].T_world_camera).color);
      const std::string view_name = v == 0 ? "top" : "orbit" + std::to_string(v - 1);
      const std::string view_words = v == 0 ? "top view" : "orbit view " + std::to_string(v - 1);
      render::draw_title_and_legend(pictures[m].back(), meshes[m].title + " (" + view_words + ")",
                                    meshes[m].legend);
      names[m].push_back("overviews/" + meshes[m].name + "_" + view_name + ".png");
      write_color_png(out / names[m].back(), pictures[m].back());
      progress.advance();
    }
  }
  progress.finish();
  for (const std::vector<std::string>& mesh_names : names) {
    written.insert(written.end(), mesh_names.begin(), mesh_names.end());
  }
  // The first two meshes top-down side by side, the second on the left, so that the name reads
  // left to right: the pipeline passes (after, before) and gets before_..._vs_after_..._top.png.
  if (meshes.size() >= 2 && !pictures[0].empty() && !pictures[1].empty()) {
    const std::string name = "overviews/" + meshes[1].name + "_vs_" + meshes[0].name + "_top.png";
    write_color_png(out / name, side_by_side(pictures[1][0], pictures[0][0]));
    written.push_back(name);
  }
  return written;
}

}  // namespace mm::pipeline
