#pragma once
// The one consistency loop of `render` and `run`: a robot's recorded frames, each compared with
// one or more maps rendered from that frame's pose in each map's frame.

#include <cstddef>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "multimesh/data/dataset.h"
#include "multimesh/data/frame.h"
#include "multimesh/data/trajectory.h"
#include "multimesh/render/consistency.h"
#include "multimesh/render/ray_caster.h"

namespace mm::render {

/// A map and the robot's poses in that map's frame.
struct ConsistencyView {
  std::string name;  ///< in captions ("before correction", "poses: groundtruth")
  const RayCaster* map = nullptr;
  const Trajectory* poses = nullptr;
};

struct ConsistencyPassOptions {
  std::size_t every = 10;      ///< one depth frame in `every`
  std::size_t max_frames = 0;  ///< depth entries visited at most; 0 = all
  /// Frames given a picture, spread evenly over the visited ones; kAllPictures = every frame.
  std::size_t pictures = 3;
  static constexpr std::size_t kAllPictures = std::numeric_limits<std::size_t>::max();
  double residual_scale_m = 0.10;  ///< colour-map ends of the residual panels
};

/// One compared frame: its residual figures in each view.
struct FrameConsistency {
  std::size_t index = 0;  ///< in depth.txt
  double timestamp = 0;
  std::vector<DepthResidualStats> per_view;
};

struct ConsistencyPassResult {
  std::vector<FrameConsistency> frames;
  /// Per view, |residual| of every compared pixel of all frames (the caller may pool several
  /// robots' before taking their stats()).
  std::vector<ResidualHistogram> residuals;
  std::size_t frames_skipped = 0;  ///< visited, but without a pose in some view
};

/// Called with each chosen frame's picture: the views' consistency images, top to bottom.
using PictureSink = std::function<void(const Frame& frame, const ColorImage& picture)>;

/// Visits the robot's depth frames (options.every, options.max_frames); each one with a pose in
/// every view is rendered from each view's pose and compared with its recorded depth. The frames
/// are read at the first view's poses. Frames are read, traced and compared several at once on
/// the TBB pool, only depth is traced and no colour read for frames without a picture, and the
/// picture sink is called in frame order from the calling thread: the results are those of a
/// frame-by-frame walk, for any thread count. A broken frame throws the error of the first one.
ConsistencyPassResult consistency_pass(const RobotRecording& robot,
                                       const std::vector<ConsistencyView>& views,
                                       const ConsistencyPassOptions& options,
                                       const PictureSink& picture);

}  // namespace mm::render
