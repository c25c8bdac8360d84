#include "dataset_args.h"

#include <spdlog/spdlog.h>

#include "multimesh/data/error.h"
#include "multimesh/data/tum_folders.h"

namespace mm::app {
namespace fs = std::filesystem;

void add_dataset_options(CLI::App& cmd, DatasetArgs& args) {
  cmd.add_option("DATASET", args.inputs,
                 "Dataset folder or its dataset.yaml; or one or more TUM RGB-D folders (rgb.txt, "
                 "depth.txt, groundtruth.txt for evaluation only), one robot each, with --camera");
  cmd.add_option("--camera", args.camera,
                 "For TUM folders: fr1, fr2, fr3 (TUM's published intrinsics and distortion, "
                 "depth factor 5000) or W,H,fx,fy,cx,cy[,depth_scale]");
}

fs::path dataset_manifest_for(const DatasetArgs& args, const fs::path& out) {
  if (args.inputs.empty()) throw InputError("a DATASET folder is required");
  const bool tum = args.inputs.size() > 1 || is_tum_folder(args.inputs[0]);
  if (!tum) {
    if (args.camera) {
      throw InputError(args.inputs[0],
                       "--camera is for TUM folders; a dataset's manifest names its camera");
    }
    return args.inputs[0];
  }
  if (!args.camera) {
    throw InputError(args.inputs[0],
                     "a TUM RGB-D folder needs --camera fr1|fr2|fr3 or W,H,fx,fy,cx,cy"
                     "[,depth_scale]");
  }
  std::vector<fs::path> folders(args.inputs.begin(), args.inputs.end());
  const DatasetManifest dataset = tum_folders_dataset(folders, tum_camera(*args.camera));
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) throw OutputError(out, "cannot create the folder: " + ec.message());
  const fs::path manifest = out / "input_dataset.yaml";
  write_dataset_manifest(dataset, manifest);
  for (const RobotRecording& r : dataset.robots) {
    spdlog::info("robot {}: TUM folder {}{}", r.id, r.sequence_dir.string(),
                 r.groundtruth ? " (its groundtruth.txt for evaluation only)" : "");
  }
  spdlog::info("camera {}: wrote {}", *args.camera, manifest.string());
  return manifest;
}

}  // namespace mm::app
