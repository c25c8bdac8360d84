#include "renders.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cstdio>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/progress.h"
#include "multimesh/data/sequence.h"
#include "multimesh/render/consistency.h"
#include "multimesh/render/rasterizer.h"
#include "multimesh/render/ray_caster.h"

namespace mm::pipeline {
namespace fs = std::filesystem;
namespace {

ResidualFigures figures_of(std::vector<float> residuals) {
  ResidualFigures f;
  f.pixels = residuals.size();
  if (residuals.empty()) return f;
  const render::DepthResidualStats s = render::residual_stats(std::move(residuals));
  f.median_abs_residual_m = s.median_abs_residual_m;
  f.inlier_ratio_3cm = s.inlier_ratio;
  return f;
}

/// `top` above `bottom` (widths padded to the wider one, black).
ColorImage stack_vertically(const ColorImage& top, const ColorImage& bottom) {
  ColorImage out(std::max(top.width, bottom.width), top.height + bottom.height);
  for (int v = 0; v < top.height; ++v)
    for (int u = 0; u < top.width; ++u)
      for (int c = 0; c < 3; ++c) out.at(u, v, c) = top.at(u, v, c);
  for (int v = 0; v < bottom.height; ++v)
    for (int u = 0; u < bottom.width; ++u)
      for (int c = 0; c < 3; ++c) out.at(u, top.height + v, c) = bottom.at(u, v, c);
  return out;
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

render::ConsistencyPanels panels_for(const render::RayCaster& caster, const RobotRecording& robot,
                                     const Frame& frame, const Pose& pose, const char* which,
                                     std::vector<float>& pooled) {
  const render::RenderedView view = caster.render(robot.camera, pose);
  render::ConsistencyPanels panels;
  panels.recorded_color = frame.color;
  panels.rendered_color = render::shaded_color(view, robot.camera);
  panels.residual = render::depth_residual(frame.depth, view.depth);
  std::vector<float> residuals = render::abs_residuals(panels.residual);
  const render::DepthResidualStats stats = render::residual_stats(residuals);
  pooled.insert(pooled.end(), residuals.begin(), residuals.end());
  char caption[256];
  std::snprintf(caption, sizeof caption,
                "%s correction: robot %s, frame %zu, t = %.3f | median |dz| = %.1f mm, within 3 "
                "cm: %.1f%%",
                which, robot.id.c_str(), frame.index, frame.timestamp,
                stats.median_abs_residual_m * 1000.0, stats.inlier_ratio * 100.0);
  panels.caption = caption;
  return panels;
}

}  // namespace

ConsistencyFigures render_consistency(const std::vector<RobotRecording>& robots,
                                      const TriangleMesh& map_before,
                                      const std::map<std::string, Trajectory>& poses_before,
                                      const TriangleMesh& map_after,
                                      const std::map<std::string, Trajectory>& poses_after,
                                      const RenderConfig& config, const fs::path& out) {
  ConsistencyFigures figures;
  std::error_code ec;
  fs::create_directories(out / "consistency", ec);
  if (ec) throw OutputError(out / "consistency", "cannot create the folder: " + ec.message());
  const render::RayCaster before(map_before);
  const render::RayCaster after(map_after);
  std::vector<float> all_before, all_after;
  for (const RobotRecording& robot : robots) {
    SequenceReader::Options options;
    options.every = config.stats_every;
    SequenceReader reader(robot, poses_after.at(robot.id), options);
    const std::size_t visits = reader.frames_to_visit();
    const std::size_t image_every =
        std::max<std::size_t>(1, visits / std::max<std::size_t>(1, config.images_per_robot));
    Progress progress("render consistency " + robot.id, visits);
    std::vector<float> robot_before, robot_after;
    Frame frame;
    std::size_t sample = 0;
    while (reader.next(frame)) {
      const auto pose_before = poses_before.at(robot.id).at(frame.timestamp);
      if (pose_before) {
        const bool picture = config.images_per_robot > 0 && sample % image_every == image_every / 2;
        const auto p_before =
            panels_for(before, robot, frame, *pose_before, "before", robot_before);
        const auto p_after =
            panels_for(after, robot, frame, frame.T_world_camera, "after", robot_after);
        if (picture) {
          char name[96];
          std::snprintf(name, sizeof name, "consistency/%s_%06zu.png", robot.id.c_str(),
                        frame.index);
          write_color_png(out / name, stack_vertically(render::compose_consistency_image(p_before),
                                                       render::compose_consistency_image(p_after)));
          figures.images.push_back(name);
        }
      }
      ++sample;
      progress.advance();
    }
    progress.finish();
    all_before.insert(all_before.end(), robot_before.begin(), robot_before.end());
    all_after.insert(all_after.end(), robot_after.begin(), robot_after.end());
    figures.before[robot.id] = figures_of(std::move(robot_before));
    figures.after[robot.id] = figures_of(std::move(robot_after));
  }
  figures.before_all = figures_of(std::move(all_before));
  figures.after_all = figures_of(std::move(all_after));
  return figures;
}

std::vector<std::string> render_overviews(
    const std::vector<std::pair<std::string, const TriangleMesh*>>& meshes,
    const Eigen::Vector3d& up, const RenderConfig& config, const fs::path& out) {
  std::vector<std::string> written;
  std::error_code ec;
  fs::create_directories(out / "overviews", ec);
  if (ec) throw OutputError(out / "overviews", "cannot create the folder: " + ec.message());
  if (meshes.empty()) return written;
  // One set of views for all meshes (from the first), so that before and after compare in place.
  const TriangleMesh& reference = *meshes.front().second;
  if (reference.triangles.empty()) return written;
  std::vector<render::OverviewView> views = {
      render::top_down_view(reference, config.overview_width, config.overview_height, up)};
  for (const auto& v : render::orbit_views(reference, config.overview_width, config.overview_height,
                                           config.overview_views, 50.0, up)) {
    views.push_back(v);
  }
  std::vector<std::vector<ColorImage>> pictures(meshes.size());
  render::RasterOptions raster_options;
  raster_options.cull_back_faces = true;  // a room seen from outside shows its inside
  Progress progress("render overviews", meshes.size() * views.size(), "views");
  for (std::size_t m = 0; m < meshes.size(); ++m) {
    if (meshes[m].second->triangles.empty()) continue;
    render::Rasterizer rasterizer(*meshes[m].second, raster_options);
    for (std::size_t v = 0; v < views.size(); ++v) {
      pictures[m].push_back(rasterizer.render(views[v].camera, views[v].T_world_camera).color);
      const std::string name = "overviews/" + meshes[m].first +
                               (v == 0 ? std::string("_top") : "_orbit" + std::to_string(v - 1)) +
                               ".png";
      write_color_png(out / name, pictures[m].back());
      written.push_back(name);
      progress.advance();
    }
  }
  progress.finish();
  // The first two meshes top-down side by side, the second on the left, so that the name reads
  // left to right: the pipeline passes (after, before) and gets before_..._vs_after_..._top.png.
  if (meshes.size() >= 2 && !pictures[0].empty() && !pictures[1].empty()) {
    const std::string name = "overviews/" + meshes[1].first + "_vs_" + meshes[0].first + "_top.png";
    write_color_png(out / name, side_by_side(pictures[1][0], pictures[0][0]));
    written.push_back(name);
  }
  return written;
}

}  // namespace mm::pipeline
