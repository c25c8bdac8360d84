// `multimesh synth OUT_DIR`: writes the built-in synthetic multi-robot dataset.

#include <spdlog/spdlog.h>

#include <algorithm>
#include <memory>
#include <vector>

#include "commands.h"
#include "multimesh/synth/synthetic_dataset.h"

namespace mm::app {

void add_synth_command(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<synth::SynthOptions>();
  auto out_dir = std::make_shared<std::string>();
  auto scene = std::make_shared<std::string>("room");
  CLI::App* cmd = app.add_subcommand(
      "synth",
      "Write a synthetic multi-robot RGB-D dataset (room, furniture, drifting odometry, "
      "loop closures with outliers, ground-truth mesh)");
  cmd->add_option("OUT_DIR", *out_dir, "Folder to write the dataset into")->required();
  cmd->add_option("--scene", *scene,
                  "room (furnished room), far (a hall seen from 3-8 m, thin structures) or close "
                  "(a table top seen from 0.3-1 m)")
      ->check(CLI::IsMember({"room", "far", "close"}))
      ->capture_default_str();
  cmd->add_option("--robots", options->robots, "Number of robots")
      ->check(CLI::Range(1, 26))
      ->capture_default_str();
  cmd->add_option("--frames", options->frames, "Frames per robot")
      ->check(CLI::Range(2, 100000))
      ->capture_default_str();
  cmd->add_option("--laps", options->scene.laps,
                  "Turns of the room's loop over the frames (room only); 1.05 * frames / 300 keeps "
                  "the default pace over a longer path")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--seed", options->seed, "Random seed (same seed, same dataset)")
      ->capture_default_str();
  cmd->add_option("--outlier-ratio", options->closures.outlier_ratio,
                  "Fraction of the loop closures that are wrong")
      ->check(CLI::Range(0.0, 0.95))
      ->capture_default_str();
  cmd->add_option("--width", options->camera.width, "Image width (focal length scales with it)")
      ->check(CLI::Range(16, 4096))
      ->capture_default_str();
  cmd->add_option("--height", options->camera.height, "Image height")
      ->check(CLI::Range(16, 4096))
      ->capture_default_str();
  cmd->add_option("--scale-bias", options->drift.scale_bias, "Odometry: relative translation error")
      ->capture_default_str();
  cmd->add_option("--yaw-bias", options->drift.yaw_bias_deg_per_m,
                  "Odometry: heading bias, degrees per metre")
      ->capture_default_str();
  cmd->add_option("--translation-walk", options->drift.translation_walk_m_per_sqrt_m,
                  "Odometry: position random walk, metres per sqrt(metre)")
      ->capture_default_str();
  cmd->add_option("--rotation-walk", options->drift.rotation_walk_deg_per_sqrt_m,
                  "Odometry: attitude random walk, degrees per sqrt(metre)")
      ->capture_default_str();
  cmd->add_option("--closure-translation-sigma", options->closures.translation_sigma_m,
                  "Inlier loop closures: translation noise, metres per axis")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--closure-rotation-sigma", options->closures.rotation_sigma_deg,
                  "Inlier loop closures: rotation noise, degrees per axis")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--closures-per-pair", options->closures.max_per_robot_pair,
                  "Inlier loop closures per robot pair (intra-robot pairs included), at most")
      ->capture_default_str();
  auto dropout_frames = std::make_shared<std::vector<std::size_t>>(std::vector<std::size_t>{
      options->faults.dropout_min_frames, options->faults.dropout_max_frames});
  cmd->add_option("--dropouts", options->faults.dropout_places,
                  "Recording faults: places per robot where the depth drops out (every other one "
                  "a whole frame lost, the others an occluder closer than the sensor's range)")
      ->capture_default_str();
  cmd->add_option("--dropout-frames", *dropout_frames,
                  "Frames each dropout lasts: MIN MAX, drawn evenly between them")
      ->expected(2)
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--exposure-change", options->faults.exposure_change,
                  "Recording faults: the colour gain steps about once a second to exp(N(0, this))")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--motion-blur", options->faults.motion_blur,
                  "Recording faults: colour exposure time as a share of the frame interval "
                  "(0 = sharp)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  cmd->add_flag(
      "--no-depth-noise", [options](std::int64_t) { options->noise.enabled = false; },
      "Write noise-free depth");
  cmd->callback([options, out_dir, scene, dropout_frames, &exit_code] {
    synth::SynthOptions o = *options;
    o.faults.dropout_min_frames = std::min((*dropout_frames)[0], (*dropout_frames)[1]);
    o.faults.dropout_max_frames = std::max((*dropout_frames)[0], (*dropout_frames)[1]);
    o.scene.kind = synth::parse_scene_kind(*scene);
    const bool noise = o.noise.enabled;
    o.noise = synth::scene_noise(o.scene.kind);
    o.noise.enabled = noise;
    // Keep the default camera's field of view at any size: f = 262.5 at 320 px wide.
    const double scale = o.camera.width / 320.0;
    o.camera.fx = o.camera.fy = 262.5 * scale;
    o.camera.cx = 0.5 * (o.camera.width - 1);
    o.camera.cy = 0.5 * (o.camera.height - 1);
    const synth::SynthSummary s = synth::generate_synthetic_dataset(*out_dir, o);
    spdlog::info("synth: wrote {} robots x {} frames ({}x{}) of the {} scene to {}; {} triangles",
                 o.robots, o.frames, o.camera.width, o.camera.height, *scene, *out_dir,
                 s.triangles);
    for (const synth::RobotSummary& r : s.robots) {
      spdlog::info(
          "synth: robot {}: path {:.2f} m, odometry drift {:.3f} m at the end, {:.3f} m max", r.id,
          r.path_length_m, r.final_drift_m, r.max_drift_m);
    }
    spdlog::info("synth: loop closures: {} inliers ({} intra, {} inter) + {} outliers; {:.1f} s",
                 s.inlier_closures, s.intra_closures, s.inter_closures, s.outlier_closures,
                 s.seconds);
    exit_code = 0;
  });
}

}  // namespace mm::app
