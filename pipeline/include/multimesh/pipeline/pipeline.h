#pragma once
// `multimesh run`: the whole multi-robot pipeline on one dataset.
//
//   per robot (its data alone): fuse + mesh in its odometry frame, choose keyframes
//   back end: pose graph (keyframes + closure frames), robust placement of the robots, GNC-TLS
//             pose-graph optimisation, corrected trajectory of every frame
//   per robot: deform its sub-maps onto the optimised trajectory (--reintegrate: also re-fuse)
//   merge, the map before correction, evaluate against ground truth where there is some, render
//   consistency and overviews
//
// Writes into OUT: config.yaml, merged.ply/.obj (merged_<root>.ply for each further group of
// robots that met), robots/<id>/merged.ply for a robot that met none, robots/<id>/mesh_odometry.ply
// and mesh_corrected.ply with output.robot_meshes, trajectories/<id>.txt (world frame, TUM),
// pose_graph.g2o, loop_closures_inliers.txt, consistency/*.png, overviews/*.png and report.json.

#include <filesystem>
#include <map>
#include <optional>
#include <string>

#include "multimesh/data/exchange.h"
#include "multimesh/pipeline/config.h"

namespace mm::pipeline {

/// The headline figures of a run (report.json has them all).
struct RunSummary {
  std::map<std::string, double> seconds;  ///< per stage, and "total"
  /// Where the dataset has ground truth trajectories.
  std::optional<double> ate_before_rmse;  ///< odometry, each robot aligned alone, pooled
  std::optional<double> ate_after_rmse;   ///< optimised, one alignment for all robots
  /// Where it also has a ground-truth mesh.
  std::optional<double> accuracy_before, accuracy_after, accuracy_groundtruth_fusion,
      accuracy_reintegrated;
  std::optional<double> completeness_before, completeness_after, completeness_groundtruth_fusion,
      completeness_reintegrated;
  int loop_closures = 0, inliers = 0, outliers = 0;
  std::string line;  ///< the one-line summary printed at the end
};

/// Runs everything; throws InputError on bad input and OutputError when OUT cannot be written.
/// Each robot's finished odometry and fusions are stored in OUT/stages/ as the run goes (removed
/// at its end unless config.output.keep_stages). With `resume`, a stage stored there under the
/// same key (a content hash of its inputs and settings) is reused instead of run again; the
/// outputs are the same, byte for byte, as those of a run that did everything.
RunSummary run_pipeline(const std::filesystem::path& dataset, const std::filesystem::path& out,
                        const PipelineConfig& config, bool resume = false);

/// The same run over the processes of `ranks` (every rank calls it alike). Each rank owns a share
/// of the robots, the contiguous block share_of_rank gives in manifest order, and reads only
/// their files: it loads their trajectories, tracks those without odometry, extracts their
/// keyframes where closures are detected, and fuses and meshes them. Rank 0 gets the results
/// (robot_messages), detects the closures, and runs the rest as a run of one process does; it
/// alone writes OUT. The outputs are those of a run of one process, byte for byte, but for the
/// report's seconds (summed over the ranks) and its "ranks" section (each rank's messages per
/// stage). An input error found on any rank ends every rank with that error. Ranks other than 0
/// return a summary of their own part. Over several ranks, rank 0 also reads every robot's frames
/// for what comes after the fusion and needs them (closure refinement, the reference fusion at
/// true poses, re-integration, the renders).
RunSummary run_pipeline(const std::filesystem::path& dataset, const std::filesystem::path& out,
                        const PipelineConfig& config, bool resume, Exchange& ranks);

}  // namespace mm::pipeline
