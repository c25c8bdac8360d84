// multimesh: multi-robot RGB-D mapping. Parses the command line, runs one command, reports errors.

#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <cstdio>
#include <exception>

#include "commands.h"
#include "multimesh/data/error.h"

int main(int argc, char** argv) {
  CLI::App app{
      "multimesh: fuses RGB-D recordings of several robots into one consistent coloured mesh"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "multimesh 0.1.0");
  int exit_code = 0;
  // Register commands here (see commands.h).
  mm::app::add_run_command(app, exit_code);
  mm::app::add_synth_command(app, exit_code);
  mm::app::add_split_command(app, exit_code);
  mm::app::add_render_command(app, exit_code);
  mm::app::add_pgo_command(app, exit_code);
  mm::app::add_eval_traj_command(app, exit_code);
  mm::app::add_map_command(app, exit_code);
  mm::app::add_loops_command(app, exit_code);
  (void)exit_code;

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const mm::InputError& e) {
    spdlog::error("{}", e.what());
    return 2;
  } catch (const mm::OutputError& e) {
    spdlog::error("cannot write output: {}", e.what());
    return 3;
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
  return exit_code;
}
