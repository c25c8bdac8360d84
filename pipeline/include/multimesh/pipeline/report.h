#pragma once
// OUT/report.json and the one-line summary of a run, from a RunRecord: the figures of every stage,
// gathered after the run (or made by hand in a test).

#include <cstddef>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "multimesh/deform/deformation_graph.h"
#include "multimesh/pipeline/closure_refinement.h"
#include "multimesh/pipeline/evaluation.h"
#include "multimesh/pipeline/robot_stages.h"
#include "multimesh/pipeline/stages.h"

namespace mm::pipeline {

struct RobotRecord {
  std::string id;
  char key_character = 0;
  std::size_t depth_frames_with_odometry = 0;
  std::string odometry_source;                               ///< "dataset", "rgbd" or "refined"
  std::size_t tracking_failures = 0, odometry_segments = 1;  ///< of "rgbd" odometry
  /// Of "rgbd" odometry: how it used colour (odometry_stats.h's colour_use) and the colour
  /// test's median chi-square (0 where it did not run).
  std::string tracking_colour_use;
  double tracking_colour_pull_median = 0;
  std::size_t tracking_repeated_frames = 0;  ///< of "rgbd" odometry: depth frames repeated
  /// Of "rgbd" odometry, each break in tracking (odometry_stats.h), and, for one the tracker did
  /// not bridge, whether a kept loop closure or sub-map registration joins the segments on its
  /// two sides.
  struct Break {
    TrackingBreak tracking;
    bool joined_by_loop_closure = false;
  };
  std::vector<Break> tracking_breaks;
  FrameCounts frames;
  std::size_t submaps = 0;
  std::size_t keyframes = 0;
  std::size_t graph_nodes = 0;
  std::size_t tsdf_active_voxels = 0;
  std::size_t tsdf_memory_bytes = 0;
  std::size_t mesh_odometry_triangles = 0;
  std::size_t mesh_corrected_triangles = 0;
  bool initialised_by_alignment = false;
  /// The merged map it is in ("merged", or "merged_<root>" for a group that met none of the
  /// first); empty: it met no other robot, and its map is written on its own.
  std::string merged_map = "merged";
  double integration_seconds = 0;
  double meshing_seconds = 0;
  double deformation_seconds = 0;
  deform::DeformationStats deformation;
};

/// Kept and rejected closures against loop_closures_truth.txt.
struct ClosureTruthCounts {
  int true_kept = 0, outliers_kept = 0, true_rejected = 0, outliers_rejected = 0;
  double precision() const;
  double recall() const;
};

struct GraphRecord {
  std::size_t nodes = 0;
  std::size_t odometry_edges = 0;
  std::size_t closures_read = 0;
  std::size_t closures_used = 0;
  std::size_t closures_skipped = 0;
  std::string closures_source;  ///< "dataset", "detect", "both" or "none"
  std::size_t closures_detected = 0;
  std::optional<loops::LoopStats> detection;
  std::size_t segment_breaks = 0;
  std::size_t inter_robot_closures = 0;
  std::size_t inter_robot_consistent = 0;
  int inliers = 0, outliers = 0;
  int gnc_iterations = 0, lm_iterations = 0;
  double initial_cost = 0, final_cost = 0;
  int components = 1;
  bool converged = false;
  std::optional<ClosureRefinementStats> refinement;
  std::vector<SubmapRegistrationStats> submap_rounds;  ///< empty if it did not run
  std::size_t submap_edges_kept = 0, submap_edges_rejected = 0;
  /// Over the kept registrations of the last round: how far the final solve leaves each one's
  /// two anchors from the relative pose it measured (mean, metres and degrees).
  double submap_translation_after = 0, submap_rotation_after_deg = 0;
  std::optional<ClosureNoiseEstimate> closure_noise;
  double closure_translation_sigma = 0, closure_rotation_sigma = 0;  ///< given to them
  /// Per robot id, its odometry's measured noise over the assumed (empty if not measured).
  std::vector<std::pair<std::string, OdometryNoiseScale>> odometry_noise;
  std::optional<ClosureTruthCounts> truth;
};

struct RunRecord {
  std::string dataset;  ///< the manifest's path
  std::string name;
  std::string output;
  std::vector<RobotRecord> robots;
  GraphRecord graph;
  std::optional<RenderResult> render;
  std::optional<TrajectoryEvaluation> trajectories;
  std::optional<MeshEvaluation> meshes;
  bool reintegrated = false;
  /// With --reintegrate: the deformation and merge seconds of the first group, which it re-fuses.
  double first_group_deformation_seconds = 0, first_group_merge_seconds = 0;
  /// "<stage> <robot>" of each stage `--resume` took from OUT/stages/ instead of running it.
  std::vector<std::string> reused_stages;
  std::map<std::string, double> seconds;  ///< per stage, and "total"
  /// A run over several processes: their count, and each rank's messages per stage
  /// (gather_traffic_json); a run of one process has 1 and none.
  int ranks = 1;
  std::string traffic_json;
};

/// The figures of the stages' results, for the report.
RobotRecord robot_record(const RobotInput& robot, const RobotMap& map,
                         const RobotCorrection& correction, const BackEndResult& back_end);
GraphRecord graph_record(const RunInputs& inputs, const BackEndResult& back_end);

/// report.json's text (docs/pipeline.md lists its fields).
std::string report_json(const RunRecord& record);
/// "run: 3 robots, 359 closures (251 kept, 108 rejected), ATE ... | s: fusion ..., total ...".
std::string summary_line(const RunRecord& record);

}  // namespace mm::pipeline
