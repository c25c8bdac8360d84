#pragma once
// The configuration options that `run` and `map` share: built-in defaults, then `--config FILE`,
// then each `--set key=value`, then the command's own flags (each a config key under another
// name), all checked once by pipeline::check_config before any work starts.

#include <CLI/CLI.hpp>
#include <optional>
#include <string>
#include <vector>

#include "multimesh/pipeline/config.h"

namespace mm::app {

struct ConfigArgs {
  std::string file;
  std::vector<std::string> sets;
  bool list = false;
  /// A flag that sets one key: its text is parsed and range-checked like a --set value.
  struct Flag {
    const char* name;  ///< "--voxel"
    const char* key;   ///< "fusion.voxel_size"
    std::optional<std::string> text;
  };
  std::vector<Flag> flags;
  /// A flag without a value that sets one key to `value` ("--no-render": render.enabled=false).
  struct Switch {
    const char* name;
    const char* key;
    const char* value;
    const char* help;
    bool given = false;
  };
  std::vector<Switch> switches;
};

/// Adds --config, --set and --list-config to `cmd`, and one option per entry of `args.flags`
/// (described by its key). `args` must outlive the parse.
void add_config_options(CLI::App& cmd, ConfigArgs& args);

/// `base`, then the file, the --set values and the flags, in that order; then check_config.
pipeline::PipelineConfig build_config(const ConfigArgs& args, const pipeline::PipelineConfig& base);

}  // namespace mm::app
