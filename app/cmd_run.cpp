// `multimesh run DATASET_DIR -o OUT`: the whole multi-robot pipeline (pipeline/pipeline.h) with a
// YAML config: built-in defaults, `--config FILE.yaml`, `--set section.key=value` for any value,
// and flags for the main ones, applied in that order (config_args.h).

#include <spdlog/spdlog.h>

#include <iostream>
#include <memory>

#include "commands.h"
#include "config_args.h"
#include "multimesh/data/error.h"
#include "multimesh/pipeline/config.h"
#include "multimesh/pipeline/pipeline.h"

namespace mm::app {
namespace {

struct RunArgs {
  std::string dataset, out;
  ConfigArgs config{
      {},
      {},
      false,
      {{"--voxel", "fusion.voxel_size", {}},
       {"--truncation", "fusion.truncation", {}},
       {"--max-depth", "fusion.max_depth", {}},
       {"--every", "fusion.every", {}},
       {"--max-frames", "fusion.max_frames", {}},
       {"--node-grid", "deformation.node_grid", {}},
       {"--threads", "threads", {}},
       {"--odometry", "frontend.odometry", {}},
       {"--closures", "frontend.loop_closures", {}}},
      {{"--reintegrate", "reintegrate", "true",
        "Also re-fuse every robot with its optimised poses (reference for "
        "deformation)"},
       {"--no-render", "render.enabled", "false", "Skip consistency images and overviews"},
       {"--no-groundtruth-fusion", "evaluation.groundtruth_fusion", "false",
        "Skip fusing with true poses (the completeness reference)"}}};
};

void run(const RunArgs& a) {
  const pipeline::PipelineConfig config = build_config(a.config, pipeline::PipelineConfig{});
  if (a.config.list) {
    std::cout << pipeline::config_to_yaml(config);
    return;
  }
  if (a.dataset.empty() || a.out.empty()) {
    throw InputError("run: DATASET_DIR and -o OUT are required");
  }
  const pipeline::RunSummary summary = pipeline::run_pipeline(a.dataset, a.out, config);
  spdlog::info("{}", summary.line);
  spdlog::info("wrote {}/report.json", a.out);
}

}  // namespace

void add_run_command(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<RunArgs>();
  CLI::App* cmd = app.add_subcommand(
      "run",
      "The whole pipeline: odometry and loop closures from the images where the dataset has "
      "none, fuse and mesh each robot in its odometry frame, robust pose-graph optimisation "
      "over the loop closures, deform and merge the meshes, render and evaluate");
  cmd->add_option("DATASET_DIR", args->dataset, "Dataset folder or its dataset.yaml");
  cmd->add_option("-o,--out", args->out, "Output folder");
  add_config_options(*cmd, args->config);
  cmd->callback([args, &exit_code] {
    run(*args);
    exit_code = 0;
  });
}

}  // namespace mm::app
