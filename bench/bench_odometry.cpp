// Odometry benchmark, our side and the comparison: multimesh's RGB-D odometry (TBB, the machine's
// threads; run it under taskset/2 cores) on one robot of a dataset, frames loaded first and only
// tracking timed, at its tracking width (OdometryOptions::max_width) and again at the recorded
// resolution (the one Open3D tracks), each printed with its resolution; then the ATE and RPE (1 s)
// of ours and, with --compare, of Open3D's trajectory from the same frames
// (bench/open3d_odometry.py), both against the robot's ground truth with the project's one metric
// implementation (pgo/trajectory_metrics.h), and the ratios.
//
// usage: bench_odometry DATASET_DIR OUT_DIR [--robot ID] [--frames N] [--no-photometric]
//                       [--unregistered-colour] [--model] [--model-voxel M]
//                       [--keyframe-overlap F] [--step-noise-chi2 X] [--prior]
//                       [--tracking-width-only]
//                       [--compare OPEN3D.txt --open3d-json OPEN3D.json | --open3d SCRIPT]
// --open3d: runs the anchor (bench/open3d_odometry.py, 2 OpenMP threads, with --prior when ours
// has it) on the same robot and frames in this run, before ours, and compares with its output.
// --prior: the robot's own odometry is the prior each frame is refined from, as `multimesh run`
// tracks a dataset that gives odometry (frontend.odometry refine); --tracking-width-only: no
// second run at the recorded resolution.

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <exception>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "multimesh/data/dataset.h"
#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/sequence.h"
#include "multimesh/data/stopwatch.h"
#include "multimesh/odometry/odometry.h"
#include "multimesh/pgo/trajectory_metrics.h"
#include "multimesh/pipeline/tracking_model.h"

namespace {

using namespace mm;

struct Arguments {
  std::filesystem::path dataset, out;
  std::string robot;
  std::size_t frames = 0;
  bool photometric = true;
  bool unregistered_colour = false;
  bool model = false;
  double model_voxel = 0.01;
  double keyframe_overlap = -1;
  double step_noise_chi2 = -1;
  bool prior = false;
  bool tracking_width_only = false;
  std::string compare, open3d_json;
  std::string open3d_script;  ///< run the anchor here and compare with it
};

std::optional<Arguments> parse(int argc, char** argv) {
  if (argc < 3) return std::nullopt;
  Arguments a;
  a.dataset = argv[1];
  a.out = argv[2];
  for (int i = 3; i < argc; ++i) {
    const std::string flag = argv[i];
    const bool has_value = i + 1 < argc;
    if (flag == "--robot" && has_value) {
      a.robot = argv[++i];
    } else if (flag == "--frames" && has_value) {
      a.frames = std::stoul(argv[++i]);
    } else if (flag == "--open3d" && has_value) {
      a.open3d_script = argv[++i];
    } else if (flag == "--compare" && has_value) {
      a.compare = argv[++i];
    } else if (flag == "--open3d-json" && has_value) {
      a.open3d_json = argv[++i];
    } else if (flag == "--unregistered-colour") {
      a.unregistered_colour = true;
    } else if (flag == "--model") {
      a.model = true;
    } else if (flag == "--keyframe-overlap" && has_value) {
      a.keyframe_overlap = std::stod(argv[++i]);
    } else if (flag == "--model-voxel" && has_value) {
      a.model_voxel = std::stod(argv[++i]);
    } else if (flag == "--no-photometric") {
      a.photometric = false;
    } else if (flag == "--step-noise-chi2" && has_value) {
      a.step_noise_chi2 = std::stod(argv[++i]);
    } else if (flag == "--prior") {
      a.prior = true;
    } else if (flag == "--tracking-width-only") {
      a.tracking_width_only = true;
    } else {
      return std::nullopt;
    }
  }
  return a;
}

pgo::TrajectoryErrors errors_against(const Trajectory& estimate, const Trajectory& truth) {
  pgo::TrajectoryMetricsOptions options;
  options.rpe_delta_seconds = 1.0;  // TUM evaluate_rpe --fixed_delta, 1 s
  return pgo::evaluate_trajectory(estimate, truth, options);
}

/// One tracking run over `frames` with `options`: its result and the tracking time alone.
struct Tracked {
  odometry::OdometryResult result;
  double ms_per_frame = 0;
  double cpu_ms_per_frame = 0;  ///< processor time of all threads: less sensitive to others' load
  int width = 0, height = 0;    ///< the finest level tracked
};

Tracked track(const std::vector<Frame>& frames, const RobotRecording& robot,
              const odometry::OdometryOptions& options, const Arguments& a,
              const Trajectory* prior) {
  pipeline::TrackingModelOptions model_options;
  model_options.voxel_size = a.model_voxel;
  odometry::FrameTracker tracker(
      robot.camera, options,
      a.model ? pipeline::make_tsdf_tracking_model(model_options, options) : nullptr);
  const Stopwatch clock;
  const std::clock_t cpu_start = std::clock();
  for (const Frame& f : frames) {
    tracker.track(f, prior ? prior->at(f.timestamp) : std::nullopt);
  }
  Tracked t;
  t.ms_per_frame = 1000 * clock.seconds() / double(frames.size());
  t.cpu_ms_per_frame =
      1000 * double(std::clock() - cpu_start) / CLOCKS_PER_SEC / double(frames.size());
  t.result = tracker.result();
  // The tracker averages 2x2 while the frame is wider than max_width.
  t.width = robot.camera.width;
  t.height = robot.camera.height;
  while (t.width > options.max_width && t.width >= 2 && t.height >= 2) {
    t.width /= 2;
    t.height /= 2;
  }
  return t;
}

void print_row(const char* label, double ours, double full, double anchor, bool have_anchor) {
  std::printf("%-34s%12.3f%12.3f", label, ours, full);
  if (have_anchor) std::printf("%12.3f%12.2f", anchor, anchor > 0 ? ours / anchor : 0);
  std::printf("\n");
}

// Runs the anchor on the same robot and frames; its trajectory and timing land in OUT/open3d.*.
void run_open3d(Arguments& a, const std::string& robot) {
  std::string command = "OMP_NUM_THREADS=2 /usr/bin/python3 '" + a.open3d_script + "' '" +
                        a.dataset.string() + "' '" + a.out.string() + "' --robot '" + robot + "'";
  if (a.frames) command += " --frames " + std::to_string(a.frames);
  if (a.prior) command += " --prior";
  command += " > '" + (a.out / "open3d.log").string() + "'";
  std::printf("running the anchor: %s\n", command.c_str());
  std::fflush(stdout);
  if (std::system(command.c_str()) != 0) {
    throw OutputError(a.out / "open3d.log", "the Open3D anchor failed (its log says why)");
  }
  a.compare = (a.out / "open3d.txt").string();
  a.open3d_json = (a.out / "open3d.json").string();
}

int run(Arguments a) {
  const DatasetManifest manifest = load_dataset(a.dataset);
  const RobotRecording& robot = a.robot.empty() ? manifest.robots.at(0) : manifest.robot(a.robot);
  if (!robot.groundtruth) throw InputError(manifest.manifest_path, "robot has no ground truth");
  if (!a.open3d_script.empty()) {
    std::filesystem::create_directories(a.out);
    run_open3d(a, robot.id);
  }
  SequenceReader::Options read_options;
  read_options.max_frames = a.frames;
  SequenceReader reader(robot, read_options);
  std::vector<Frame> frames;
  for (Frame f; reader.next(f);) frames.push_back(f);
  odometry::OdometryOptions options;
  options.photometric = a.photometric;
  options.photometric_in_all_directions = !a.unregistered_colour;
  if (a.keyframe_overlap >= 0) options.keyframe_min_overlap = a.keyframe_overlap;
  if (a.step_noise_chi2 >= 0) options.step_noise_chi2 = a.step_noise_chi2;
  if (a.prior && !robot.odometry) {
    throw InputError(manifest.manifest_path, "--prior: robot " + robot.id + " has no odometry");
  }
  const std::optional<Trajectory> prior =
      a.prior ? std::optional<Trajectory>(read_tum_trajectory(*robot.odometry)) : std::nullopt;
  const Trajectory* prior_ptr = prior ? &*prior : nullptr;
  const Tracked ours = track(frames, robot, options, a, prior_ptr);
  // The same frames at the recorded resolution (Open3D's), for the time and accuracy it costs.
  odometry::OdometryOptions full_options = options;
  full_options.max_width = robot.camera.width;
  const Tracked full =
      a.tracking_width_only ? ours : track(frames, robot, full_options, a, prior_ptr);
  const odometry::OdometryResult& result = ours.result;
  std::filesystem::create_directories(a.out);
  write_tum_trajectory(a.out / "ours.txt", result.trajectory);
  write_tum_trajectory(a.out / "ours_full_resolution.txt", full.result.trajectory);
  const Trajectory truth = read_tum_trajectory(*robot.groundtruth);
  const pgo::TrajectoryErrors errors = errors_against(result.trajectory, truth);
  const pgo::TrajectoryErrors full_errors = errors_against(full.result.trajectory, truth);

  const bool compare = !a.compare.empty();
  pgo::TrajectoryErrors anchor;
  double anchor_ms = 0;
  if (compare) {
    anchor = errors_against(read_tum_trajectory(a.compare), truth);
    if (!a.open3d_json.empty()) {
      anchor_ms = nlohmann::json::parse(std::ifstream(a.open3d_json))["ms_per_frame"];
    }
  }
  std::size_t keyframes = 0, aligned = 0, steps = 0;
  double inlier_sum = 0;
  for (const FrameTrackingQuality& q : result.stats.frame_quality) {
    keyframes += q.keyframe;
    if (q.repeated || q.iterations == 0) continue;  // held or a segment's first: not aligned
    ++aligned;
    inlier_sum += q.inlier_fraction;
    steps += std::size_t(q.iterations);
  }
  std::printf(
      "mean inlier fraction %.3f; colour %s (test median chi-square %.1f); %zu repeated frames\n",
      aligned ? inlier_sum / double(aligned) : 0.0, result.stats.colour_use.c_str(),
      result.stats.colour_pull_median, result.stats.repeated_frames);
  std::printf("%zu frames of robot %s, %zu keyframes, %zu segments, %zu tracking failures (ours)\n",
              frames.size(), robot.id.c_str(), keyframes, result.stats.segments.size(),
              result.stats.failures);
  std::printf("Gauss-Newton steps a frame aligned: %.2f (mean over %zu frames)\n",
              aligned ? double(steps) / double(aligned) : 0.0, aligned);
  // Open3D's script tracks the images as recorded.
  const std::string resolution = std::to_string(ours.width) + "x" + std::to_string(ours.height);
  const std::string full_resolution =
      std::to_string(full.width) + "x" + std::to_string(full.height);
  std::printf("%-34s%12s%12s%12s%12s\n", "", "multimesh", "full res.", compare ? "Open3D" : "",
              compare ? "ours/O3D" : "");
  const std::string recorded =
      std::to_string(robot.camera.width) + "x" + std::to_string(robot.camera.height);
  std::printf("%-34s%12s%12s%12s\n", "resolution tracked", resolution.c_str(),
              full_resolution.c_str(), compare ? recorded.c_str() : "");
  print_row("tracking, ms/frame", ours.ms_per_frame, full.ms_per_frame, anchor_ms, compare);
  std::printf("%-34s%12.3f%12.3f\n", "tracking, processor ms/frame", ours.cpu_ms_per_frame,
              full.cpu_ms_per_frame);
  print_row("ATE RMSE, cm", 100 * errors.ate_rmse, 100 * full_errors.ate_rmse,
            100 * anchor.ate_rmse, compare);
  print_row("RPE (1 s) translation RMSE, cm", 100 * errors.rpe_translation_rmse,
            100 * full_errors.rpe_translation_rmse, 100 * anchor.rpe_translation_rmse, compare);
  print_row("RPE (1 s) rotation RMSE, deg", errors.rpe_rotation_rmse_deg,
            full_errors.rpe_rotation_rmse_deg, anchor.rpe_rotation_rmse_deg, compare);
  print_row("tracking, frames/s", 1000 / ours.ms_per_frame, 1000 / full.ms_per_frame,
            anchor_ms > 0 ? 1000 / anchor_ms : 0, compare && anchor_ms > 0);
  const nlohmann::json report = {{"frames", frames.size()},
                                 {"width", ours.width},
                                 {"height", ours.height},
                                 {"ms_per_frame", ours.ms_per_frame},
                                 {"cpu_ms_per_frame", ours.cpu_ms_per_frame},
                                 {"segments", result.stats.segments.size()},
                                 {"failures", result.stats.failures},
                                 {"ate_rmse", errors.ate_rmse},
                                 {"rpe_translation_rmse", errors.rpe_translation_rmse},
                                 {"rpe_rotation_rmse_deg", errors.rpe_rotation_rmse_deg},
                                 {"full_resolution_width", full.width},
                                 {"full_resolution_height", full.height},
                                 {"full_resolution_ms_per_frame", full.ms_per_frame},
                                 {"full_resolution_ate_rmse", full_errors.ate_rmse},
                                 {"open3d_ate_rmse", anchor.ate_rmse},
                                 {"open3d_rpe_translation_rmse", anchor.rpe_translation_rmse},
                                 {"open3d_rpe_rotation_rmse_deg", anchor.rpe_rotation_rmse_deg},
                                 {"open3d_ms_per_frame", anchor_ms}};
  write_text_file_atomically(a.out / "ours.json", report.dump(1) + "\n");
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const std::optional<Arguments> arguments = parse(argc, argv);
  if (!arguments) {
    std::fprintf(stderr,
                 "usage: %s DATASET_DIR OUT_DIR [--robot ID] [--frames N] [--no-photometric] "
                 "[--unregistered-colour] [--model] [--model-voxel M] [--keyframe-overlap F] "
                 "[--step-noise-chi2 X] [--prior] [--tracking-width-only] [--compare OPEN3D.txt "
                 "--open3d-json OPEN3D.json]\n",
                 argv[0]);
    return 2;
  }
  try {
    return run(*arguments);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_odometry: %s\n", e.what());
    return 2;
  }
}
