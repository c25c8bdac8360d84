#pragma once
// Plain TUM RGB-D folders (rgb.txt, depth.txt, groundtruth.txt beside rgb/ and depth/) as a dataset
// without a manifest: one robot per folder, the camera from TUM's published calibration or given.

#include <filesystem>
#include <string>
#include <vector>

#include "multimesh/data/camera.h"
#include "multimesh/data/dataset.h"

namespace mm {

/// A folder that holds rgb.txt and depth.txt and no dataset.yaml.
bool is_tum_folder(const std::filesystem::path& dir);

/// The camera of `spec`: "fr1", "fr2" or "fr3" (TUM's published colour intrinsics at 640 x 480, to
/// which the recordings' depth is registered, with their distortion coefficients; depth factor
/// 5000), or "W,H,fx,fy,cx,cy[,depth_scale]" (depth_scale 5000 if left out). Throws InputError
/// naming the option for anything else.
PinholeCamera tum_camera(const std::string& spec);

/// The dataset of `folders`, each a TUM folder (is_tum_folder): robots "a", "b", ... in the order
/// given, each with the camera, its groundtruth.txt if it has one (for evaluation only), no
/// odometry and no loop closures (the front end makes them). Throws InputError naming the first
/// folder that is not a TUM folder.
DatasetManifest tum_folders_dataset(const std::vector<std::filesystem::path>& folders,
                                    const PinholeCamera& camera);

/// Writes `dataset` as a dataset.yaml (paths absolute), whole or not at all, so that a run on it
/// can be repeated. Throws OutputError.
void write_dataset_manifest(const DatasetManifest& dataset, const std::filesystem::path& file);

}  // namespace mm
