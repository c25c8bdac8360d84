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
/// |residual| of every valid pixel.
std::vector<float> abs_residuals(const DepthResidual& residual);
/// abs_residuals(depth_residual(recorded, rendered)) without the two images in between, for
/// frames whose residual is not drawn. Throws std::invalid_argument if the images differ in size.
std::vector<float> abs_depth_residuals(const DepthImage& recorded, const DepthImage& rendered);

/// |residual|s pooled over many frames in memory that does not grow with them: a histogram of
/// kBinWidthM bins up to kMaxM (larger ones in one last bin) and an exact count of those within
/// the inlier threshold. Its median is the centre of the bin holding the residual of rank n / 2
/// (within half a bin of residual_stats' median for an odd count; max_m if that bin is the last),
/// its inlier ratio exact. A long recording compares hundreds of millions of pixels, which as
/// floats would be gigabytes.
class ResidualHistogram {
 public:
  static constexpr double kBinWidthM = 5e-5;  ///< 0.05 mm: far below any depth sensor's noise
  static constexpr double kMaxM = 2.0;

  explicit ResidualHistogram(double inlier_threshold_m = 0.03);
  void add(float abs_residual);
  /// Pools `other` (of the same inlier threshold) into this one.
  void add(const ResidualHistogram& other);
  std::size_t count() const { return count_; }
  DepthResidualStats stats() const;
  /// The counts regrouped into `bins` bins of `fine_per_bin` of ours each (width fine_per_bin *
  /// kBinWidthM, from 0), then one bin for everything beyond them: bins + 1 counts that sum to
  /// count(). For a plot of the distribution, where 40 000 bins of 0.05 mm are too fine.
  std::vector<std::uint64_t> coarse_counts(std::size_t fine_per_bin, std::size_t bins) const;

 private:
  double inlier_threshold_m_;
  std::vector<std::uint64_t> bins_;
  std::size_t count_ = 0;
  std::size_t inliers_ = 0;
};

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
