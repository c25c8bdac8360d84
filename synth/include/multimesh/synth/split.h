#pragma once
// `multimesh split`: a single-robot recording with ground truth becomes an N-robot dataset of
// consecutive segments, each with a simulated drifting odometry in its own frame and loop closures
// (intra- and inter-segment) between frames whose recorded depths overlap under the ground truth.
// Images are not copied: each robot folder holds symbolic links `depth` and `rgb` to the source's
// image folders, and its depth.txt / rgb.txt list only its segment.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "multimesh/synth/closures.h"
#include "multimesh/synth/drift.h"

namespace mm::synth {

struct SplitOptions {
  int robots = 3;
  std::string source_robot;  ///< id in the source manifest; empty = its only robot
  std::uint64_t seed = 1;
  std::size_t overlap_frames = 0;   ///< frames shared by consecutive segments
  std::size_t keyframe_every = 10;  ///< frames whose depth is read for loop-closure overlap tests
  DriftModel drift;
  ClosureOptions closures = [] {
    ClosureOptions c;
    c.outlier_ratio = 0.0;
    c.min_overlap = 0.4;
    return c;
  }();
};

struct SplitSummary {
  std::vector<std::size_t> frames_per_robot;
  std::size_t inlier_closures = 0, outlier_closures = 0;
};

/// Reads `source` (a dataset folder or its dataset.yaml), writes the split dataset into `out_dir`.
/// Throws InputError if the source robot has no ground truth or too few frames.
SplitSummary split_dataset(const std::filesystem::path& source,
                           const std::filesystem::path& out_dir, const SplitOptions& options);

}  // namespace mm::synth
