#pragma once
// Every value of a `multimesh run`, with built-in defaults, read from YAML (`--config FILE.yaml`),
// settable one key at a time (`--set section.key=value`), and written back as the effective config
// (OUT/config.yaml). The stage libraries' own option structs are embedded, so their defaults are
// the pipeline's unless the constructor of PipelineConfig says otherwise (and why).

#include <cstddef>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "multimesh/deform/deformation_graph.h"
#include "multimesh/deform/keyframes.h"
#include "multimesh/loops/detect.h"
#include "multimesh/loops/keyframes.h"
#include "multimesh/odometry/odometry.h"
#include "multimesh/pgo/optimize.h"
#include "multimesh/pgo/robust_init.h"
#include "multimesh/pipeline/tracking_model.h"
#include "multimesh/registration/icp.h"
#include "multimesh/tsdf/tsdf_volume.h"

namespace mm::pipeline {

/// Where each robot's odometry comes from.
enum class OdometrySource {
  kAuto,     ///< refined from the dataset's where it has some, else tracked from the images
  kDataset,  ///< the dataset's as given; a robot without one is an error
  kRgbd,     ///< always tracked from the images (the dataset's, if any, is not used)
  /// Tracked from the images with the dataset's odometry as the prior: its motion is each
  /// frame's initial guess, and it places the frames the images cannot track (so no break is
  /// left to closures). A robot without one is an error. The images' registration is finer than
  /// wheel or visual-inertial odometry between consecutive frames, and a sub-map fused at
  /// drifting poses is blurred for good (docs/odometry.md).
  kRefine,
};
/// Where the loop closures come from.
enum class ClosureSource {
  kAuto,     ///< the dataset's where it has a loop_closures file, else detected from the images
  kDataset,  ///< the dataset's only; none if it has no file
  kDetect,   ///< detected from the images only
  kBoth,     ///< the dataset's and the detected ones
};

/// The front end of a run on raw recordings: RGB-D odometry (odometry/) and loop-closure
/// detection (loops/). Ground truth is never a pose source.
struct FrontEndConfig {
  OdometrySource odometry = OdometrySource::kAuto;
  ClosureSource loop_closures = ClosureSource::kAuto;
  odometry::OdometryOptions tracking;
  /// Track against a TSDF of the segment's frames (frame to model) rather than the keyframe's
  /// depth alone (docs/odometry.md: on 7-Scenes ATE 3.0 against 4.9 cm, on the synthetic room
  /// 3.7 against 1.9 mm).
  bool tracking_model = false;
  TrackingModelOptions model;
  loops::KeyframeOptions keyframes;
  loops::LoopOptions detection;
};

struct FusionConfig {
  tsdf::TsdfOptions tsdf;
  std::size_t every = 1;       ///< fuse one depth frame in `every`
  std::size_t max_frames = 0;  ///< per robot, 0 = all
  /// Marching cubes skips voxels whose accumulated weight is below this (noise seen once).
  double min_weight = 0.0;
  /// Odometry path (metres) after which a robot's fusion starts a new sub-map; 0 = one TSDF for
  /// the whole sequence. In one TSDF, a place seen again after the odometry drifted is fused a
  /// second time beside its first copy (18 cm apart at the synthetic loops' ends), and no
  /// deformation can tell the copies apart; sub-maps short enough to drift little keep them in
  /// separate meshes that each follow the keyframes that saw them. Used for the odometry-frame
  /// maps only: fusion with true or optimised poses is one TSDF. The drift inside a sub-map
  /// blurs it too, and no deformation takes the blur out: on the 7-Scenes split's hand-held drift
  /// (4 degrees per metre) 47% of rendered pixels were within 3 cm after correction at 2 m, 65% at
  /// 1 m, 66% at 0.5 m; with the merged map fused into one TSDF, 1 m against 2 m took the merged
  /// map's accuracy from 2.37 to 1.54 mm on synth --seed 7 --frames 360 and from 3.01 to 2.32 mm on
  /// the synthetic default (1 cm voxels; re-fusing at the same optimised poses gives 1.05 and 2.04
  /// mm), for 12-13 % more merge time and 0.34 s of deformation against 0.27.
  double submap_length = 1.0;
};

/// Standard deviations of the relative-pose measurements, turned into g2o information matrices
/// diag(1/sigma_t^2 x3, 1/sigma_r^2 x3) (rotation in radians of geodesic angle, as the pgo stage
/// reads it: kappa = 1/(2 sigma_r^2) makes the chordal rotation cost theta^2 / sigma_r^2).
struct PoseGraphNoise {
  /// Odometry between two nodes a path length d apart: sigma^2 = floor^2 + per_sqrt_m^2 * d, the
  /// variance of a random walk, so that closely spaced nodes (a closure frame next to a keyframe)
  /// are not over-trusted relative to long ones.
  double odometry_translation_sigma = 0.002;            ///< metres, floor
  double odometry_translation_sigma_per_sqrt_m = 0.02;  ///< metres per sqrt(metre)
  double odometry_rotation_sigma = 0.002;               ///< radians, floor
  double odometry_rotation_sigma_per_sqrt_m = 0.02;     ///< radians per sqrt(metre)
  /// Loop closures from RGB-D registration: a few millimetres and a fraction of a degree (the
  /// synthetic and split closures have 3 mm and 0.2 degrees per axis). A little looser than that:
  /// on the synthetic default 5 mm / 0.005 rad gave 3.9 mm ATE against 4.5 mm at 3 mm / 0.0035
  /// rad and 5.0 mm at 1 cm / 0.01 rad, the odometry's bias being no Gaussian either.
  double loop_translation_sigma = 0.005;  ///< metres
  double loop_rotation_sigma = 0.005;     ///< radians
};

/// Loop closures re-measured by ICP between the depth frames they name (closure_refinement.h).
struct ClosureRefinementConfig {
  bool enabled = true;
  /// A registration is used only if it paired this share of the source frame's samples, held all
  /// six directions (conditioning, see IcpResult), converged, and moved the measured pose by no
  /// more than the bounds: anything else keeps the closure as measured.
  double min_overlap = 0.3;
  double min_conditioning = 1e-3;
  double max_translation_change = 0.05;  ///< metres
  double max_rotation_change_deg = 3.0;
  /// The refinements are used only if their changes are, on average, no larger than the measured
  /// closures' noise allows: the mean over the n refined closures of each change's squared
  /// Mahalanobis distance under that closure's own information (measured by its registration for
  /// a detected closure, by closure_noise.h for the dataset's) within this quantile of what n
  /// closures as noisy as stated give: the mean of n chi-square variables with 6 degrees of
  /// freedom, chi-square with 6n over n (mean 6; 7.5 at 0.99 for 30 closures, 6.8 for 100). Depth
  /// and poses that disagree systematically (on the 7-Scenes split ICP moved closures 13 mm and
  /// 0.6 degrees on average, mean 13.5, and used, it took the ATE from 3.7 to 9.4 mm;
  /// docs/pipeline.md has what was found of why) exceed it.
  double mean_change_confidence = 0.99;
  /// Closures registered first, spread over the file; the rest are skipped when these already
  /// exceed the bound for their number.
  std::size_t sample_size = 64;
  /// ICP options; its prior on the measured pose is the closure's own noise (its edge's
  /// information), and a refined closure's information is the ICP's posterior.
  registration::IcpOptions icp;
};

/// Overlapping sub-maps registered to each other after the robust solve (submap_registration.h):
/// their shared surfaces constrain far more than the given closures' frame pairs do.
struct SubmapRegistrationConfig {
  SubmapRegistrationConfig() {
    // The solved poses are centimetres off where the closures were few and noisy (1-3 cm
    // after the robust solve on synthetic rooms with 1.5 cm closures); the closures' 5 cm first
    // gate is their refinement's, which starts from a closure's own measurement.
    icp.initial_gate = 0.10;
  }
  bool enabled = true;
  /// Register, solve, and register again from the solved poses: a start some centimetres off
  /// converges in the first round, and the second measures from where the first left the graph.
  std::size_t rounds = 2;
  /// The sub-maps' surfaces, thinned to one point per cell of this side (metres; 0 = twice
  /// fusion's voxel size), tell which keyframes see one another's surfaces.
  double cell = 0;
  /// Two keyframes' views overlap if this share of what each sees of its own sub-map lies in the
  /// other's view (the given closures' synthetic front end asks 30 % both ways too).
  double min_view_overlap = 0.3;
  /// Each keyframe is registered with at most this many keyframes of other sub-maps, those whose
  /// views overlap its own most.
  std::size_t pairs_per_keyframe = 4;
  /// A registration is used if it paired this share of the source's samples, held all six
  /// directions, converged, and moved the solved relative pose by no more than the bounds: the
  /// closure refinement's gates.
  double min_overlap = 0.3;
  double min_conditioning = 1e-3;
  double max_translation_change = 0.10;  ///< metres
  double max_rotation_change_deg = 5.0;
  /// Nor is one whose result puts more than this share of the source's samples in front of what
  /// the target camera saw (IcpResult::free_space_violation): two look-alike places laid on top
  /// of each other by a wrong closure, whose walls agree and whose furniture does not.
  double max_free_space_violation = 0.05;
  /// Depth-frame ICP; its prior on the solved relative pose is PoseGraphNoise's loop-closure noise
  /// (as the closure refinement's), and the edge gets the information of its pairs alone.
  registration::IcpOptions icp;
};

struct RenderConfig {
  bool enabled = true;
  /// Residual statistics are pooled over every `stats_every`-th depth frame of each robot.
  std::size_t stats_every = 10;
  /// Consistency images (before above after) per robot, evenly spread over its sampled frames.
  std::size_t images_per_robot = 3;
  int overview_width = 1024;
  int overview_height = 768;
  int overview_views = 2;  ///< orbit views, plus one top-down view
};

/// The merged map: every robot's corrected sub-maps fused into one TSDF (stage_merge.cpp).
struct MergeConfig {
  /// Voxel size of the merged map, metres; 0 = fusion.tsdf.voxel_size. Its truncation keeps
  /// fusion's ratio of truncation to voxel size.
  double voxel_size = 0;
  /// Each corrected sub-map is rendered from one in `view_every` of its frames' optimised poses,
  /// and those virtual views are fused. Each view is an exact depth image of a surface its frames
  /// already averaged, so far fewer views than frames cover it: 10 against 5 gave the same merged
  /// accuracy (1.542 / 1.545 mm on synth --seed 7 --frames 360, 2.34 / 2.33 mm on the synthetic
  /// default) and consistency (98.71 / 98.64 %, 98.65 / 98.65 %; 7-Scenes split 80.86 / 80.65 %),
  /// completeness 0.5-0.7 % lower, and took the merge and the map before correction from 12.3 to
  /// 9.6 s on seed 7 (7-Scenes split 6.4 to 3.5 s).
  std::size_t view_every = 10;
  /// Voxel size of each robot's map before correction (uncorrected_map), metres; 0 = twice the
  /// merged map's. Its truncation keeps fusion's ratio too. The map before correction keeps
  /// every copy of a place that drift moved apart by more than its truncation as a sheet of its
  /// own, so it grows with the path times the drift; twice the voxel is a quarter of the
  /// triangles per sheet, and copies up to twice as far apart become one.
  double before_voxel_size = 0;
};
struct OutputConfig {
  bool ply = true;
  /// OBJ beside PLY only when asked (`--format obj|both`): most viewers read PLY, and an OBJ is
  /// three to four times its size.
  bool obj = false;
  /// Each robot's odometry-frame and corrected meshes (robots/<id>/): for inspecting one robot;
  /// off by default, since at fusion's resolution with overlapping sub-maps they are several times
  /// the merged map's size.
  bool robot_meshes = false;
  /// Keep OUT/stages/ (each robot's odometry and fusions, as `run --resume` reuses them) after a
  /// run that succeeded: for a later --resume with other back-end, merge or render settings. Off
  /// by default: a killed run keeps them anyway, and at fusion's resolution they are about the
  /// size of the robots' meshes.
  bool keep_stages = false;
};

struct EvaluationConfig {
  /// Where the dataset has ground truth: also fuse every robot with its true poses (the reference
  /// that completeness and --reintegrate are compared against).
  bool groundtruth_fusion = true;
  double completeness_threshold = 0.05;  ///< metres
  double sample_spacing = 0.01;  ///< metres between surface samples for the mesh metrics ...
  /// ... but at most this many samples per map (and on the reference), spread evenly by area: a
  /// fixed count on room-sized maps, so that the metrics' cost does not grow with the map (at 1 cm
  /// a room gave millions). The mean of 200,000 distances is exact to well under 1 % of itself.
  std::size_t samples = 200'000;
};

struct PipelineConfig {
  PipelineConfig();

  FrontEndConfig frontend;
  FusionConfig fusion;
  deform::KeyframeSelection keyframes;
  PoseGraphNoise pose_graph;
  ClosureRefinementConfig closure_refinement;
  SubmapRegistrationConfig submap_registration;
  pgo::RobustInitOptions robust_init;
  pgo::PgoOptions pgo;
  deform::DeformationOptions deformation;
  MergeConfig merge;
  RenderConfig render;
  OutputConfig output;
  EvaluationConfig evaluation;
  /// Also re-fuse every robot with its optimised poses (the exact reference for the deformation).
  bool reintegrate = false;
  int threads = 0;  ///< 0 = every core; results do not depend on it

  /// Where each value that is not a built-in default came from ("run.yaml:12", "--set",
  /// "--voxel"), by dotted key: for messages only, never written to OUT/config.yaml.
  std::map<std::string, std::string> origins;
};

/// Reads `file` on top of `base`: keys it names replace base's values, others stay. Unknown keys
/// warn (naming the file and line); a value of the wrong type or out of range, or a file that is
/// not YAML, throws InputError naming the file, line and key.
PipelineConfig load_config(const std::filesystem::path& file, const PipelineConfig& base = {});

/// Sets one value by its dotted key ("fusion.voxel_size") from text as it would appear in YAML.
/// Throws InputError naming `source` (e.g. "--set") and the key for an unknown key or a bad value.
void set_config_value(PipelineConfig& config, const std::string& key, const std::string& value,
                      const std::string& source = "--set");

/// The effective config as YAML that load_config() reads back to the same values.
std::string config_to_yaml(const PipelineConfig& config);

/// "key: value" lines of every dotted key that starts with `prefix` ("fusion.",
/// "frontend.tracking_"), in config_keys() order: the settings one stage reads, for the keys under
/// which `run --resume` finds that stage's stored result.
std::string config_values_under(const PipelineConfig& config, const std::string& prefix);

/// Every dotted key, in the order config_to_yaml writes them.
std::vector<std::string> config_keys();

/// The one check of every option, run before any work starts: each value against its range
/// (whatever set it: a file, --set, a flag, or a default of the pipeline or of a stage library),
/// then the values that constrain each other (depth ranges, truncation against voxel size).
/// Throws InputError naming `source`, the key, its value and where it came from.
void check_config(const PipelineConfig& config, const std::string& source);

}  // namespace mm::pipeline
