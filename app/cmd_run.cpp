// `multimesh run DATASET_DIR -o OUT`: the whole multi-robot pipeline (pipeline/pipeline.h) with a
// YAML config: built-in defaults, `--config FILE.yaml`, `--set section.key=value` for any value,
// and flags for the main ones, applied in that order (config_args.h).

#include <spdlog/spdlog.h>

#include <iostream>
#include <memory>
#include <optional>

#include "commands.h"
#include "config_args.h"
#include "dataset_args.h"
#include "multimesh/data/error.h"
#include "multimesh/data/scratch_folder.h"
#include "multimesh/mpi/mpi_exchange.h"
#include "multimesh/pipeline/config.h"
#include "multimesh/pipeline/pipeline.h"
#include "multimesh/report/html_report.h"

namespace mm::app {
namespace {

struct RunArgs {
  DatasetArgs data;
  std::string out;
  std::optional<std::string> format;
  bool resume = false;
  bool mpi = false;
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

/// --format as the two output keys it stands for, after the --set values (so that it wins).
ConfigArgs with_format(ConfigArgs config, const std::optional<std::string>& format) {
  if (!format) return config;
  config.sets.push_back(std::string("output.ply=") + (*format != "obj" ? "true" : "false"));
  config.sets.push_back(std::string("output.obj=") + (*format != "ply" ? "true" : "false"));
  return config;
}

/// The run over the ranks of mpirun. An error found on one rank alone ends every rank
/// (MPI_Abort, with exit code 3 for an output error as in a run of one process), since the others
/// would wait for its messages forever; input errors all ranks agree on end each normally. A rank
/// other than 0 writes nothing into OUT: TUM folders get their manifest in a folder of its own.
void run_over_ranks(const RunArgs& a, const pipeline::PipelineConfig& config) {
  MpiExchange ranks;
  if (ranks.rank() != 0) spdlog::set_pattern("[rank " + std::to_string(ranks.rank()) + "] %v");
  try {
    std::optional<ScratchFolder> manifest_folder;
    std::filesystem::path manifest;
    if (ranks.rank() == 0) {
      manifest = dataset_manifest_for(a.data, a.out);
    } else {
      manifest_folder.emplace("manifest-rank" + std::to_string(ranks.rank()));
      manifest = dataset_manifest_for(a.data, manifest_folder->path());
    }
    const pipeline::RunSummary summary =
        pipeline::run_pipeline(manifest, a.out, config, a.resume, ranks);
    spdlog::info("{}", summary.line);
    if (ranks.rank() != 0) return;
    spdlog::info("wrote {}/report.json", a.out);
    spdlog::info("wrote {}", report::write_html_report(a.out).string());
  } catch (const InputError&) {
    throw;
  } catch (const OutputError& e) {
    spdlog::critical("rank {}: {}", ranks.rank(), e.what());
    ranks.abort(3);  // the exit code of an output error in a run of one process
  } catch (const std::exception& e) {
    spdlog::critical("rank {}: {}", ranks.rank(), e.what());
    ranks.abort(1);
  }
}

void run(const RunArgs& a) {
  const pipeline::PipelineConfig config =
      build_config(with_format(a.config, a.format), pipeline::PipelineConfig{});
  if (a.config.list) {
    std::cout << pipeline::config_to_yaml(config);
    return;
  }
  if (a.data.inputs.empty() || a.out.empty()) {
    throw InputError("run: DATASET and -o OUT are required");
  }
  if (a.mpi) {
    run_over_ranks(a, config);
    return;
  }
  const pipeline::RunSummary summary =
      pipeline::run_pipeline(dataset_manifest_for(a.data, a.out), a.out, config, a.resume);
  spdlog::info("{}", summary.line);
  spdlog::info("wrote {}/report.json", a.out);
  spdlog::info("wrote {}", report::write_html_report(a.out).string());
}

}  // namespace

void add_run_command(CLI::App& app, int& exit_code) {
  auto args = std::make_shared<RunArgs>();
  CLI::App* cmd = app.add_subcommand(
      "run",
      "The whole pipeline: odometry and loop closures from the images where the dataset has "
      "none, fuse and mesh each robot in its odometry frame, robust pose-graph optimisation "
      "over the loop closures, deform and merge the meshes, render and evaluate");
  add_dataset_options(*cmd, args->data);
  cmd->add_option("-o,--out", args->out, "Output folder");
  cmd->add_option("--format", args->format,
                  "Merged map format: ply (default), obj or both (output.ply, output.obj)")
      ->check(CLI::IsMember({"ply", "obj", "both"}));
  cmd->add_flag("--resume", args->resume,
                "Reuse each robot's odometry and fusions that an earlier run into OUT stored "
                "(OUT/stages/) where its images, poses and settings are unchanged; the outputs "
                "are those of a full run");
  cmd->add_flag("--mpi", args->mpi,
                "Share the robots out over the ranks of mpirun (contiguous blocks in manifest "
                "order): each rank tracks, fuses and meshes its own, rank 0 does the rest and "
                "alone writes OUT; the outputs are those of a run of one process");
  add_config_options(*cmd, args->config);
  cmd->callback([args, &exit_code] {
    run(*args);
    exit_code = 0;
  });
}

}  // namespace mm::app
