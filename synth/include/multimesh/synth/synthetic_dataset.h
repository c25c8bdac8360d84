#pragma once
// The synthetic multi-robot dataset: robots moving through the procedural room (scene.h), each
// frame ray-cast with Embree, with Kinect-like depth noise, written in the format of
// dataset-format.md with ground truth, drifting odometry, loop closures (with outliers) and the
// ground-truth mesh.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "multimesh/data/camera.h"
#include "multimesh/data/image.h"
#include "multimesh/data/trajectory.h"
#include "multimesh/synth/closures.h"
#include "multimesh/synth/drift.h"
#include "multimesh/synth/scene.h"

namespace mm::synth {

/// Axial noise of a Kinect v1 as measured by Nguyen, Izadi and Lovell (3DIMPVT 2012):
/// sigma_z = 0.0012 + 0.0019 (z - 0.4)^2 + 0.0001 / sqrt(z) * theta^2 / (pi/2 - theta)^2, with
/// theta the angle between the ray and the surface normal; no measurement outside [min, max] range
/// or beyond `max_incidence_deg`, and a small share of random drop-outs.
struct DepthNoiseModel {
  bool enabled = true;
  double min_range_m = 0.4;
  double max_range_m = 5.0;
  double max_incidence_deg = 80.0;
  double dropout = 0.005;
  double sigma_scale = 1.0;  ///< multiplies kinect_depth_sigma (a sensor of another precision)
};

/// The sensor model a scene is recorded with: the Kinect's for the room, a longer range and a
/// quarter of its noise for the far hall, a shorter minimum range for the close table.
DepthNoiseModel scene_noise(SceneKind kind);

/// Standard deviation of the depth noise at z-depth `z` and incidence `theta` (radians).
double kinect_depth_sigma(double z, double theta);

/// `depth` with noise added; `normal` (camera frame) gives the incidence. Deterministic for a seed.
DepthImage add_depth_noise(const DepthImage& depth, const Image<float, 3>& normal,
                           const PinholeCamera& camera, const DepthNoiseModel& model,
                           std::uint64_t seed);

/// What real recordings do that a clean render does not, each off by default (docs/rendering.md,
/// "Recording faults"). Deterministic for the dataset's seed; the ground truth is the camera's
/// true path throughout.
struct RecordingFaults {
  /// Places per robot where the depth drops out for dropout_min_frames..dropout_max_frames
  /// consecutive frames (drawn evenly), spread over the recording away from its ends. Every other
  /// place is a whole frame lost (no depth at all), the others a camera that passes closer to
  /// something than the sensor's minimum range: an occluder fills the middle of the view, its
  /// depth missing and its colour dark, with a rim of the room around it.
  std::size_t dropout_places = 0;
  std::size_t dropout_min_frames = 1;
  std::size_t dropout_max_frames = 10;
  /// Exposure changes: the colour gain steps at random frames (about one step a second) to
  /// exp(N(0, exposure_change)) of the nominal; 0 = a fixed exposure.
  double exposure_change = 0;
  /// Motion blur: the colour is the mean of 5 renders over the last `motion_blur` of the frame
  /// interval before the frame's stamp (an exposure time as a share of the frame interval);
  /// 0 = sharp. Depth stays sharp (a Kinect's depth is one instant's pattern).
  double motion_blur = 0;
};

struct SynthOptions {
  int robots = 3;
  std::size_t frames = 300;  ///< per robot
  std::uint64_t seed = 1;
  double frame_rate = 30.0;
  double first_stamp = 1000.0;
  /// 320x240 (half VGA, Kinect focal length halved): the demo fuses 2 x 3 x 300 frames at 1 cm
  /// voxels in well under its 5 minutes; --width/--height 640 480 gives full VGA.
  PinholeCamera camera{320, 240, 262.5, 262.5, 159.5, 119.5, 5000.0};
  SceneOptions scene;
  DriftModel drift;
  DepthNoiseModel noise;
  ClosureOptions closures;
  RecordingFaults faults;
  std::size_t keyframe_every = 5;  ///< frames considered for loop closures
};

/// Camera poses T_world_camera of robot `robot` (0-based of `robots`): a smooth closed loop around
/// the room that ends a little past its start (it revisits it) and crosses the others' paths,
/// looking outwards at the walls and furniture with a swaying heading and pitch. For the other
/// scene kinds, their own loops (fusion_scenes.h).
Trajectory robot_trajectory(int robot, int robots, std::size_t frames, double frame_rate,
                            double first_stamp, const SceneOptions& scene);

struct RobotSummary {
  std::string id;
  std::size_t frames = 0;
  double path_length_m = 0;
  double final_drift_m = 0;  ///< |odometry - ground truth| at the last frame, in the world frame
  double max_drift_m = 0;
};

struct SynthSummary {
  std::vector<RobotSummary> robots;
  std::size_t triangles = 0;
  std::size_t inlier_closures = 0, intra_closures = 0, inter_closures = 0;
  std::size_t outlier_closures = 0;
  double seconds = 0;
};

/// Writes the whole dataset into `out_dir` (created if needed); dataset.yaml is written last, so a
/// folder without it is an interrupted run. Throws OutputError when a file cannot be written.
SynthSummary generate_synthetic_dataset(const std::filesystem::path& out_dir,
                                        const SynthOptions& options);

/// Robot ids of the synthetic and split datasets: "a", "b", ... (GTSAM symbol characters).
std::string robot_id(int index);

/// What a manifest names besides each robot's sequence and ground truth.
struct ManifestParts {
  bool odometry = true;            ///< robot_<id>/odometry.txt
  bool loop_closures = true;       ///< loop_closures.txt
  bool ground_truth_mesh = false;  ///< gt_mesh.ply
};

/// Writes dataset.yaml for robots in folders robot_<id>/ with groundtruth.txt (and the parts).
void write_manifest(const std::filesystem::path& dir, const std::string& name,
                    const PinholeCamera& camera, const std::vector<std::string>& robot_ids,
                    const ManifestParts& parts);

}  // namespace mm::synth
