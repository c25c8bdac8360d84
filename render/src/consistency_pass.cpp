#include "multimesh/render/consistency_pass.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstdio>
#include <exception>
#include <optional>

#include "multimesh/data/error.h"
#include "multimesh/data/progress.h"
#include "multimesh/data/sequence.h"

namespace mm::render {
namespace {

// Frames decoded, traced and compared at once: enough to keep every core busy between the serial
// steps, few enough that their images stay small beside the maps (about 10 MB a frame at VGA).
constexpr std::size_t kFramesPerBatch = 8;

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

/// `rendered` (the view's map from the frame's pose) compared with the frame; |residual| of every
/// compared pixel into `pooled`. With `rendered_color`, the view's picture joins `picture`.
DepthResidualStats compare(const RobotRecording& robot, const Frame& frame,
                           const ConsistencyView& view, const DepthImage& rendered,
                           const ColorImage* rendered_color, double scale_m,
                           ResidualHistogram& pooled, ColorImage* picture) {
  if (!picture) {
    std::vector<float> residuals = abs_depth_residuals(frame.depth, rendered);
    for (float r : residuals) pooled.add(r);
    return residual_stats(std::move(residuals));
  }
  ConsistencyPanels panels;
  panels.residual = depth_residual(frame.depth, rendered);
  std::vector<float> residuals = abs_residuals(panels.residual);
  for (float r : residuals) pooled.add(r);
  const DepthResidualStats stats = residual_stats(std::move(residuals));
  panels.recorded_color = frame.color;
  panels.rendered_color = *rendered_color;
  panels.residual_scale_m = scale_m;
  panels.caption = caption_of(robot, frame, view.name, stats);
  const ColorImage image = compose_consistency_image(panels);
  *picture = picture->width == 0 ? image : stack_vertically(*picture, image);
  return stats;
}

/// Every `step`-th visited frame, starting half a step in, gets a picture.
bool wants_picture(std::size_t sample, std::size_t visits, std::size_t pictures) {
  if (pictures == 0) return false;
  if (pictures == ConsistencyPassOptions::kAllPictures) return true;
  const std::size_t step = std::max<std::size_t>(1, visits / pictures);
  return sample % step == step / 2;
}

/// One frame of a batch: what the walk over the list decided, then what its worker found.
struct FrameJob {
  SequenceReader::FrameToLoad request;
  bool with_picture = false;
  Frame frame;
  bool posed_in_every_view = false;
  FrameConsistency figures;
  std::vector<ResidualHistogram> residuals;  ///< per view
  ColorImage picture;
  std::exception_ptr error;
};

/// The frame read (with its colour only if it gets a picture: the others never show it), rendered
/// from each view's pose and compared. Only depth is traced for frames without a picture.
void run_job(const RobotRecording& robot, const std::vector<ConsistencyView>& views,
             const ConsistencyPassOptions& options, const SequenceReader& depth_reader,
             const SequenceReader& color_reader, FrameJob& job) {
  job.frame = (job.with_picture ? color_reader : depth_reader).load(job.request);
  std::vector<Pose> poses = {job.frame.T_world_camera};
  for (std::size_t v = 1; v < views.size(); ++v) {
    if (const auto pose = views[v].poses->at(job.frame.timestamp)) poses.push_back(*pose);
  }
  if (poses.size() < views.size()) return;
  job.posed_in_every_view = true;
  job.figures = {job.frame.index, job.frame.timestamp, {}};
  job.residuals.resize(views.size());
  for (std::size_t v = 0; v < views.size(); ++v) {
    DepthImage depth;
    ColorImage color;
    if (job.with_picture) {
      RenderedView rendered = views[v].map->render(robot.camera, poses[v]);
      color = shaded_color(rendered, robot.camera);
      depth = std::move(rendered.depth);
    } else {
      depth = views[v].map->render_depth(robot.camera, poses[v]);
    }
    job.figures.per_view.push_back(compare(
        robot, job.frame, views[v], depth, job.with_picture ? &color : nullptr,
        options.residual_scale_m, job.residuals[v], job.with_picture ? &job.picture : nullptr));
  }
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
  reader_options.load_color = false;
  SequenceReader reader(robot, *views.front().poses, reader_options);
  reader_options.load_color = true;
  SequenceReader color_reader(robot, reader_options);
  const std::size_t visits = reader.frames_to_visit();
  ConsistencyPassResult result;
  result.residuals.resize(views.size());
  Progress progress("render consistency " + robot.id, visits);
  std::vector<FrameJob> batch;
  for (std::size_t sample = 0;;) {
    batch.clear();
    while (batch.size() < kFramesPerBatch) {
      const std::optional<SequenceReader::FrameToLoad> request = reader.next_to_load();
      if (!request) break;
      FrameJob& job = batch.emplace_back();
      job.request = *request;
      job.with_picture = wants_picture(sample++, visits, options.pictures);
    }
    if (batch.empty()) break;
    // Frames are independent: decoding, comparing and composing one overlaps another's rays.
    tbb::parallel_for(std::size_t(0), batch.size(), [&](std::size_t i) {
      try {
        run_job(robot, views, options, reader, color_reader, batch[i]);
      } catch (...) {
        batch[i].error = std::current_exception();
      }
    });
    // In frame order, so that pictures, figures and the first error are those of a serial walk.
    for (FrameJob& job : batch) {
      if (job.error) std::rethrow_exception(job.error);
      (job.with_picture ? color_reader : reader).note_loaded(job.frame);
      progress.advance();
      if (!job.posed_in_every_view) {
        ++result.frames_skipped;
        continue;
      }
      for (std::size_t v = 0; v < views.size(); ++v) result.residuals[v].add(job.residuals[v]);
      if (job.with_picture && picture) picture(job.frame, job.picture);
      result.frames.push_back(std::move(job.figures));
    }
  }
  progress.finish();
  result.frames_skipped += reader.frames_skipped();
  return result;
}

}  // namespace mm::render
