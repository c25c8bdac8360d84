#pragma once
// The dataset a command reads: a dataset folder (or its dataset.yaml), or plain TUM RGB-D folders
// with a camera (`--camera`), which are written out as a manifest for the run to read and to be
// repeated from.

#include <CLI/CLI.hpp>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace mm::app {

struct DatasetArgs {
  std::vector<std::string> inputs;    ///< DATASET_DIR, or one or more TUM folders
  std::optional<std::string> camera;  ///< fr1 | fr2 | fr3 | W,H,fx,fy,cx,cy[,depth_scale]
};

/// Adds the DATASET positional (one or more) and --camera to `cmd`.
void add_dataset_options(CLI::App& cmd, DatasetArgs& args);

/// The manifest to read: the one dataset folder or .yaml as given, or, for TUM folders,
/// OUT/input_dataset.yaml written from them (tum_folders.h). Throws InputError for TUM folders
/// without --camera, --camera beside a manifest, or more than one input that is not a TUM folder.
std::filesystem::path dataset_manifest_for(const DatasetArgs& args,
                                           const std::filesystem::path& out);

}  // namespace mm::app
