// `multimesh run DATASET_DIR -o OUT`: the whole multi-robot pipeline (pipeline/pipeline.h) with a
// YAML config: built-in defaults, `--config FILE.yaml`, `--set section.key=value` for any value,
// and flags for the main ones. Flags apply after the file, in the order: file, --set, flags.

#include <spdlog/spdlog.h>

#include <iostream>
#include <memory>

#include "commands.h"
#include "multimesh/data/error.h"
#include "multimesh/pipeline/config.h"
#include "multimesh/pipeline/pipeline.h"

namespace mm::app {
namespace {

struct RunArgs {
  std::string dataset, out, config_file;
  std::vector<std::string> sets;
  bool list_config = false;
  // Main values: applied only if given.
  std::optional<double> voxel, truncation, max_depth, node_grid;
  std::optional<std::size_t> every, max_frames;
  std::optional<int> threads;
  bool reintegrate = false, no_render = false, no_groundtruth_fusion = false;
};

void run(const RunArgs& a) {
  if (a.list_config) {
    std::cout << pipeline::config_to_yaml(pipeline::PipelineConfig{});
    return;
  }
  if (a.dataset.empty() || a.out.empty()) {
    throw InputError("run: DATASET_DIR and -o OUT are required");
  }
  pipeline::PipelineConfig config;
  if (!a.config_file.empty()) config = pipeline::load_config(a.config_file);
  for (const std::string& s : a.sets) {
    const auto eq = s.find('=');
    if (eq == std::string::npos) throw InputError("--set " + s + ": expected key=value");
    pipeline::set_config_value(config, s.substr(0, eq), s.substr(eq + 1));
  }
  if (a.voxel) config.fusion.tsdf.voxel_size = *a.voxel;
  if (a.truncation) config.fusion.tsdf.truncation = *a.truncation;
  if (a.max_depth) config.fusion.tsdf.max_depth = *a.max_depth;
  if (a.node_grid) config.deformation.node_grid = *a.node_grid;
  if (a.every) config.fusion.every = *a.every;
  if (a.max_frames) config.fusion.max_frames = *a.max_frames;
  if (a.threads) config.threads = *a.threads;
  if (a.reintegrate) config.reintegrate = true;
  if (a.no_render) config.render.enabled = false;
  if (a.no_groundtruth_fusion) config.evaluation.groundtruth_fusion = false;
  pipeline::check_config(config, "command line");
  const pipeline::RunSummary summary = pipeline::run_pipeline(a.dataset, a.out, config);
  spdlog::info("{}", summary.line);
  spdlog::info("wrote {}/report.json", a.out);
}

}  // namespace

void add_run_command(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<RunArgs>();
  CLI::App* cmd = app.add_subcommand(
      "run",
      "The whole pipeline: fuse and mesh each robot in its odometry frame, robust pose-graph "
      "optimisation over the loop closures, deform and merge the meshes, render and evaluate");
  cmd->add_option("DATASET_DIR", args->dataset, "Dataset folder or its dataset.yaml");
  cmd->add_option("-o,--out", args->out, "Output folder");
  cmd->add_option("--config", args->config_file, "YAML config (keys: --list-config)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--set", args->sets, "Any config value: section.key=value (repeatable)");
  cmd->add_flag("--list-config", args->list_config, "Print the default config as YAML and exit");
  cmd->add_option("--voxel", args->voxel, "fusion.voxel_size, metres")->check(CLI::PositiveNumber);
  cmd->add_option("--truncation", args->truncation, "fusion.truncation, metres")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--max-depth", args->max_depth, "fusion.max_depth, metres")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--every", args->every, "fusion.every: fuse one frame in N")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--max-frames", args->max_frames, "fusion.max_frames per robot (0 = all)");
  cmd->add_option("--node-grid", args->node_grid, "deformation.node_grid, metres")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--threads", args->threads, "threads (0 = every core)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_flag("--reintegrate", args->reintegrate,
                "Also re-fuse every robot with its optimised poses (reference for deformation)");
  cmd->add_flag("--no-render", args->no_render, "Skip consistency images and overviews");
  cmd->add_flag("--no-groundtruth-fusion", args->no_groundtruth_fusion,
                "Skip fusing with true poses (the completeness reference)");
  cmd->callback([args, &exit_code] {
    run(*args);
    exit_code = 0;
  });
}

}  // namespace mm::app
