#pragma once
// The dataset manifest (dataset.yaml) and the per-robot recordings it names (dataset-format.md).

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "multimesh/data/camera.h"
#include "multimesh/data/pose.h"

namespace mm {

struct RobotRecording {
  std::string id;                                 ///< short unique string ("a", "0", ...)
  PinholeCamera camera;                           ///< the robot's own, or the dataset's
  std::filesystem::path sequence_dir;             ///< absolute: folder in TUM RGB-D layout
  std::optional<std::filesystem::path> odometry;  ///< absolute, TUM trajectory in the robot's frame
  std::optional<std::filesystem::path>
      groundtruth;  ///< absolute, TUM trajectory in the world frame
};

struct DatasetManifest {
  std::filesystem::path manifest_path;  ///< the dataset.yaml that was read
  std::string name;
  std::vector<RobotRecording> robots;
  std::optional<std::filesystem::path> loop_closures;      ///< absolute
  std::optional<std::filesystem::path> ground_truth_mesh;  ///< absolute

  /// The robot with this id; throws InputError naming the manifest if there is none.
  const RobotRecording& robot(const std::string& id) const;
};

/// Reads `dir/dataset.yaml` (or the file itself if a .yaml path is given). Throws InputError for a
/// missing camera, a robot named twice, a missing sequence folder, and so on. Unknown keys warn.
DatasetManifest load_dataset(const std::filesystem::path& dir_or_manifest);

/// A measured relative pose between two frames named by robot id and depth timestamp.
struct LoopClosure {
  std::string robot_i;
  double stamp_i = 0;
  std::string robot_j;
  double stamp_j = 0;
  Pose T_ci_cj = Pose::Identity();  ///< frame j's camera in frame i's camera
  std::size_t line = 0;  ///< 1-based line of the file it was read from (0: not read from a file)
};

std::vector<LoopClosure> read_loop_closures(const std::filesystem::path& file);
/// Written whole or not at all.
void write_loop_closures(const std::filesystem::path& file,
                         const std::vector<LoopClosure>& closures);

/// One line of loop_closures_truth.txt, the side file a synthetic dataset writes beside
/// loop_closures.txt, line for line in the same order: `robot_i stamp_i robot_j stamp_j tx ty tz
/// qx qy qz qw inlier`, with blank lines and '#' comments as in loop_closures.txt.
struct ClosureTruth {
  LoopClosure truth;   ///< the closure's frames, and in T_ci_cj its TRUE relative pose
  bool inlier = true;  ///< 1: the measured pose is the true one plus small noise; 0: an outlier
};

/// Every record of a loop_closures_truth.txt. InputError naming the file and line on a malformed
/// line (wrong field count, a number that does not parse, a zero quaternion, inlier not 0 or 1).
std::vector<ClosureTruth> read_closure_truth_records(const std::filesystem::path& file);
/// The inlier flags of read_closure_truth_records, in file order.
std::vector<bool> read_closure_truth(const std::filesystem::path& file);
/// Written whole or not at all.
void write_closure_truth(const std::filesystem::path& file,
                         const std::vector<ClosureTruth>& closures);

}  // namespace mm
