#pragma once
// Consistency of a map with what a sensor recorded: the depth residual between a recorded depth
// image and the map rendered from the same pose, its statistics, and a picture of it.

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "multimesh/data/image.h"

namespace mm::render {

/// Pixels where both depths are valid (> 0) and how well they agree.
struct DepthResidualStats {
  std::size_t both_valid = 0;        ///< pixels with a recorded and a rendered depth
  double median_abs_residual_m = 0;  ///< median |recorded - rendered| over those pixels
  double inlier_ratio = 0;           ///< fraction of them with |residual| <= threshold
  double inlier_threshold_m = 0.03;
};

/// recorded - rendered per pixel where both are valid; 0 elsewhere (and `valid` false).
struct DepthResidual {
  Image<float> residual;
  Image<std::uint8_t> valid;
};

/// Throws std::invalid_argument if the images differ in size.
DepthResidual depth_residual(const DepthImage& recorded, const DepthImage& rendered);

/// Statistics of a set of residuals (for one frame, or pooled over many).
DepthResidualStats residual_stats(std::vector<float> abs_residuals,
                                  double inlier_threshold_m = 0.03);
/// |residual| of every valid pixel, for pooling over frames.
std::vector<float> abs_residuals(const DepthResidual& residual);

struct ConsistencyPanels {
  std::optional<ColorImage> recorded_color;  ///< absent: a grey "no colour" panel
  ColorImage rendered_color;
  DepthResidual residual;
  double residual_scale_m = 0.10;  ///< residuals at +-scale get the colour map's ends
  std::string caption;             ///< one line above the panels (frame, stamp, figures)
};

/// Recorded colour | rendered colour | colour-mapped residual with a labelled scale bar, side by
/// side. Panels are resized to the residual's size. Invalid residual pixels are dark grey.
ColorImage compose_consistency_image(const ConsistencyPanels& panels);

/// Diverging blue-white-red colour map of value / scale clamped to [-1, 1].
std::array<std::uint8_t, 3> diverging_color(double value, double scale);

}  // namespace mm::render
