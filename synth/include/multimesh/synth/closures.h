#pragma once
// Loop closures from ground truth: frames whose views overlap (they see the same surfaces) are
// paired, their true relative pose is perturbed by a small noise (inliers), and a requested
// fraction of wrong relative poses is mixed in (outliers). The truth about each closure goes to a
// side file (loop_closures_truth.txt) for tests and evaluation.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "multimesh/data/camera.h"
#include "multimesh/data/dataset.h"
#include "multimesh/data/image.h"
#include "multimesh/data/pose.h"

namespace mm::synth {

/// A frame summarised for overlap tests: its true pose, a sub-sampled depth image and the world
/// points that depth sees.
struct ViewSample {
  std::string robot_id;
  std::size_t frame = 0;  ///< index in the robot's depth.txt
  double stamp = 0;
  Pose T_world_camera = Pose::Identity();
  PinholeCamera camera;  ///< of the sub-sampled depth
  DepthImage depth;      ///< sub-sampled, metres, 0 = none
  std::vector<Eigen::Vector3d> points_world;
};

/// Keeps every `stride`-th pixel of `depth` (taken with `camera`).
ViewSample make_view_sample(std::string robot_id, std::size_t frame, double stamp,
                            const Pose& T_world_camera, const PinholeCamera& camera,
                            const DepthImage& depth, int stride);

/// Fraction of a's points that b sees at the depth b measured there (within 3 cm + 2% of range).
double view_overlap(const ViewSample& a, const ViewSample& b);

/// A front end that proposes a closure wherever a frame sees what another saw (as Kimera-Multi
/// checks every keyframe) and verifies it by RGB-D registration. Measured on the synthetic default
/// (2026-12-14): with the older 12 closures per robot pair at 50% overlap, even noise-free closures
/// left the optimised trajectories 11 mm off (the graph was not rigid: the odometry's 1% scale bias
/// survived between closures); at 30% overlap and no practical cap, noise-free closures give 0.9
/// mm.
struct ClosureOptions {
  std::size_t min_frame_gap = 90;  ///< intra-robot pairs closer in time are odometry, not closures
  double min_overlap = 0.3;        ///< both ways: enough shared surface for ICP to lock
  double max_angle_deg = 60.0;     ///< between the two viewing directions
  std::size_t max_per_robot_pair = 200;  ///< per (robot_i, robot_j), intra pairs included
  std::size_t min_spacing = 10;          ///< frames between two closures of the same robot pair
  /// Inlier noise, per axis: point-to-plane ICP between two overlapping Kinect frames is good to a
  /// few millimetres and a fraction of a degree (depth noise averages over thousands of points;
  /// what remains is calibration and surface-structure bias), far below the 1 cm / 0.5 degrees
  /// per axis assumed before.
  double translation_sigma_m = 0.003;
  double rotation_sigma_deg = 0.2;
  double outlier_ratio = 0.3;  ///< outliers / all closures written, in [0, 1)
};

struct TruthClosure {
  LoopClosure measured;            ///< what loop_closures.txt says
  Pose T_true = Pose::Identity();  ///< the true T_ci_cj
  bool inlier = true;
};

/// Inliers between overlapping views, then outliers on random pairs; sorted by robot and stamp.
/// Deterministic for a seed.
std::vector<TruthClosure> make_loop_closures(const std::vector<ViewSample>& views,
                                             const ClosureOptions& options, std::uint64_t seed);

/// Writes loop_closures.txt (the measured poses) and loop_closures_truth.txt (the true poses and
/// the inlier flags, mm::write_closure_truth) into `dir`, in the same order.
void write_closures(const std::filesystem::path& dir, const std::vector<TruthClosure>& closures);

}  // namespace mm::synth
