// `multimesh split SOURCE OUT_DIR`: a single-robot recording with ground truth becomes N robots.

#include <spdlog/spdlog.h>

#include <memory>

#include "commands.h"
#include "multimesh/synth/split.h"

namespace mm::app {

void add_split_command(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<synth::SplitOptions>();
  auto source = std::make_shared<std::string>();
  auto out_dir = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand(
      "split",
      "Split a single-robot recording with ground truth into an N-robot dataset of "
      "consecutive segments with simulated drifting odometry and loop closures "
      "(images are linked, not copied)");
  cmd->add_option("SOURCE", *source, "Source dataset folder or its dataset.yaml")->required();
  cmd->add_option("OUT_DIR", *out_dir, "Folder to write the split dataset into")->required();
  cmd->add_option("--robots", options->robots, "Number of segments / robots")
      ->check(CLI::Range(1, 26))
      ->capture_default_str();
  cmd->add_option("--robot", options->source_robot, "Source robot id (default: its only robot)");
  cmd->add_option("--seed", options->seed, "Random seed")->capture_default_str();
  cmd->add_option("--overlap", options->overlap_frames, "Frames shared by consecutive segments")
      ->capture_default_str();
  cmd->add_option("--outlier-ratio", options->closures.outlier_ratio,
                  "Fraction of the loop closures that are wrong")
      ->check(CLI::Range(0.0, 0.95))
      ->capture_default_str();
  cmd->add_option("--yaw-bias", options->drift.yaw_bias_deg_per_m,
                  "Odometry: heading bias, degrees per metre")
      ->capture_default_str();
  cmd->add_option("--scale-bias", options->drift.scale_bias, "Odometry: relative translation error")
      ->capture_default_str();
  cmd->add_flag("--no-odometry{false}", options->with_odometry,
                "Write no simulated odometry (a raw recording for `multimesh odometry`)");
  cmd->add_flag("--no-closures{false}", options->with_closures,
                "Write no loop closures (a raw recording for `multimesh loops`)");
  cmd->callback([options, source, out_dir, &exit_code] {
    const synth::SplitSummary s = synth::split_dataset(*source, *out_dir, *options);
    std::string frames;
    for (std::size_t n : s.frames_per_robot)
      frames += (frames.empty() ? "" : ", ") + std::to_string(n);
    spdlog::info("split: {} robots ({} frames) in {}; loop closures: {} inliers + {} outliers",
                 s.frames_per_robot.size(), frames, *out_dir, s.inlier_closures,
                 s.outlier_closures);
    exit_code = 0;
  });
}

}  // namespace mm::app
