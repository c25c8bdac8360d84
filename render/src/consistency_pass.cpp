#include "multimesh/render/consistency_pass.h"

#include <algorithm>
#include <cstdio>
#include <optional>

#include "multimesh/data/error.h"
#include "multimesh/data/progress.h"
#include "multimesh/data/sequence.h"

namespace mm::render {
namespace {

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

std::string caption_of(const RobotRecording& robot, const Frame& frame, const std::string& view,
                       const DepthResidualStats& stats) {
  char caption[256];
  std::snprintf(caption, sizeof caption,
                "%s: robot %s, frame %zu, t = %.3f | median |dz| = %.1f mm, within 3 cm: %.1f%%",
                view.c_str(), robot.id.c_str(), frame.index, frame.timestamp,
                stats.median_abs_residual_m * 1000.0, stats.inlier_ratio * 100.0);
  return caption;
}

/// The frame compared with one view's map; its residuals join `pooled`.
DepthResidualStats compare(const RobotRecording& robot, const Frame& frame,
                           const ConsistencyView& view, const Pose& pose, double scale_m,
                           ResidualHistogram& pooled, ColorImage* picture) {
  const RenderedView rendered = view.map->render(robot.camera, pose);
  ConsistencyPanels panels;
  panels.residual = depth_residual(frame.depth, rendered.depth);
  std::vector<float> residuals = abs_residuals(panels.residual);
  for (float r : residuals) pooled.add(r);
  const DepthResidualStats stats = residual_stats(std::move(residuals));
  if (picture) {
    panels.recorded_color = frame.color;
    panels.rendered_color = shaded_color(rendered, robot.camera);
    panels.residual_scale_m = scale_m;
    panels.caption = caption_of(robot, frame, view.name, stats);
    const ColorImage image = compose_consistency_image(panels);
    *picture = picture->width == 0 ? image : stack_vertically(*picture, image);
  }
  return stats;
}

/// Every `step`-th visited frame, starting half a step in, gets a picture.
bool wants_picture(std::size_t sample, std::size_t visits, std::size_t pictures) {
  if (pictures == 0) return false;
  if (pictures == ConsistencyPassOptions::kAllPictures) return true;
  const std::size_t step = std::max<std::size_t>(1, visits / pictures);
  return sample % step == step / 2;
}

}  // namespace

ConsistencyPassResult consistency_pass(const RobotRecording& robot,
                                       const std::vector<ConsistencyView>& views,
                                       const ConsistencyPassOptions& options,
                                       const PictureSink& picture) {
  if (views.empty()) throw std::invalid_argument("consistency_pass: no view");
  SequenceReader::Options reader_options;
  reader_options.every = std::max<std::size_t>(1, options.every);
  reader_options.max_frames = options.max_frames;
  SequenceReader reader(robot, *views.front().poses, reader_options);
  const std::size_t visits = reader.frames_to_visit();
  ConsistencyPassResult result;
  result.residuals.resize(views.size());
  Progress progress("render consistency " + robot.id, visits);
  Frame frame;
  for (std::size_t sample = 0; reader.next(frame); ++sample) {
    std::vector<Pose> poses = {frame.T_world_camera};
    for (std::size_t v = 1; v < views.size(); ++v) {
      if (const auto pose = views[v].poses->at(frame.timestamp)) poses.push_back(*pose);
    }
    progress.advance();
    if (poses.size() < views.size()) {
      ++result.frames_skipped;
      continue;
    }
    const bool with_picture = wants_picture(sample, visits, options.pictures);
    ColorImage image;
    FrameConsistency f{frame.index, frame.timestamp, {}};
    for (std::size_t v = 0; v < views.size(); ++v) {
      f.per_view.push_back(compare(robot, frame, views[v], poses[v], options.residual_scale_m,
                                   result.residuals[v], with_picture ? &image : nullptr));
    }
    if (with_picture && picture) picture(frame, image);
    result.frames.push_back(std::move(f));
  }
  progress.finish();
  result.frames_skipped += reader.frames_skipped();
  return result;
}

}  // namespace mm::render
