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
  /// Off, the split is a raw recording (images and ground truth only) for a front end to run on:
  /// no simulated odometry, no loop closures.
  bool with_odometry = true;
  bool with_closures = true;
  /// Hand-held RGB-D visual odometry, not wheel odometry: it drifts by a few percent of the path
  /// and a few degrees per metre (DVO-class odometry on the TUM RGB-D benchmark's hand-held
  /// sequences drifts by centimetres per second). A 7-Scenes segment of 1000 / 3 frames walks
  /// about 2.5 m while turning 150 degrees; the synthetic robots' drift (1%, 1 deg/m) left it about
  /// 6 mm off after alignment, too little for a correction to show.
  DriftModel drift = [] {
    DriftModel d;
    d.scale_bias = 0.03;
    d.yaw_bias_deg_per_m = 4.0;
    d.translation_walk_m_per_sqrt_m = 0.01;
    d.rotation_walk_deg_per_sqrt_m = 0.5;
    return d;
  }();
  ClosureOptions closures = [] {
    ClosureOptions c;
    c.outlier_ratio = 0.0;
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
