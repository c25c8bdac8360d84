#pragma once
// Private to the pipeline: the per-robot stages a run has finished, kept in OUT/stages/ so that
// `multimesh run --resume` after a kill (or with other back-end settings) reuses them instead of
// tracking and fusing every frame again.
//
// A stage's result is stored under a key: a content hash of everything it was computed from (the
// robot's image lists and every image's bytes, its camera, the poses it used, the config keys it
// reads). A stored result is reused only if its key is the one this run computes and its files
// read back whole, so changed images, poses or settings rerun the stage. Each result is one JSON
// file (the small fields, doubles written to round-trip exactly) plus, for maps, one binary PLY
// (floats exact); the JSON is written last and names the PLY's own hash, so a run killed between
// the two files never pairs a new mesh with an old description. A fusion that streams its sub-maps
// writes them to OUT/stages/<robot>/<stage>_submaps/ as it goes; its JSON names each one's hash.

#include <cstdint>
#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "multimesh/data/dataset.h"
#include "multimesh/data/trajectory.h"
#include "multimesh/odometry/odometry.h"
#include "multimesh/pipeline/config.h"
#include "multimesh/pipeline/robot_stages.h"

namespace mm::pipeline {

/// Incremental 64-bit content hash (XXH3) of the inputs of one stage.
class StageKey {
 public:
  StageKey();
  ~StageKey();
  StageKey(const StageKey&) = delete;
  StageKey& operator=(const StageKey&) = delete;

  StageKey& add(const std::string& text);
  StageKey& add(double value);
  StageKey& add(std::uint64_t value);
  StageKey& add(const Trajectory& poses);  ///< stamps and every matrix entry, exactly
  StageKey& add(const std::vector<double>& values);
  StageKey& add(const PinholeCamera& camera);
  /// The file's bytes (or a marker if it cannot be read, so that a missing file changes the key).
  StageKey& add_file(const std::filesystem::path& file);
  /// 16 hexadecimal digits.
  std::string hex() const;

 private:
  void add_bytes(const void* data, std::size_t size);
  void* state_;
};

/// The content hash of a robot's recording: its camera, depth.txt and rgb.txt, and the bytes of
/// every image they list. Read once per robot and run; it costs one read of the images.
std::string recording_fingerprint(const RobotRecording& robot);

/// OUT/stages/<robot>/<stage>.json (+ .ply): stores every finished stage; loads one only when the
/// run resumes.
class StageCache {
 public:
  /// `dir` is OUT/stages. With `reuse` false nothing is loaded (a fresh run), but every finished
  /// stage is still stored, so that a later --resume finds it.
  StageCache(std::filesystem::path dir, bool reuse);

  /// The key of a robot's RGB-D odometry: its recording and the tracking settings.
  /// The key of a robot's tracking: its recording, the tracking settings, and the prior odometry
  /// (null: none).
  std::string odometry_key(const RobotRecording& robot, const PipelineConfig& config,
                           const Trajectory* prior);
  /// The key of fusion `stage` of a robot at `poses`: its recording, the poses, the segment
  /// starts that split its sub-maps, and the fusion settings.
  std::string fusion_key(const RobotRecording& robot, const std::string& stage,
                         const Trajectory& poses, const std::vector<double>& segment_starts,
                         const PipelineConfig& config);

  /// RGB-D odometry of a robot (odometry::track_sequence's result).
  std::optional<odometry::OdometryResult> load_odometry(const std::string& robot,
                                                        const std::string& key);
  void store_odometry(const std::string& robot, const std::string& key,
                      const odometry::OdometryResult& result) const;

  /// A fusion of a robot: `stage` is "fusion" (odometry frame), "groundtruth_fusion" or
  /// "reintegration".
  std::optional<FusedMap> load_fused_map(const std::string& robot, const std::string& stage,
                                         const std::string& key);
  /// A fused map whose sub-maps are streamed (FusedMap::submap_folder) must stream them through
  /// submap_folder(robot, stage): they are stored where they are, by their hashes.
  void store_fused_map(const std::string& robot, const std::string& stage, const std::string& key,
                       const FusedMap& map) const;
  /// Where fusion `stage` of a robot streams its sub-maps' meshes:
  /// OUT/stages/<robot>/<stage>_submaps.
  std::filesystem::path submap_folder(const std::string& robot, const std::string& stage) const;

  /// "<stage> <robot>" of every stage reused so far, in order.
  const std::vector<std::string>& reused() const { return reused_; }
  /// Seconds spent hashing, storing and loading so far.
  double seconds() const { return seconds_; }
  /// Removes OUT/stages (after a successful run that is not asked to keep it).
  void remove() const;

 private:
  std::filesystem::path file(const std::string& robot, const std::string& stage,
                             const char* extension) const;
  void note_reused(const std::string& robot, const std::string& stage);
  /// recording_fingerprint of the robot, computed on first use.
  const std::string& fingerprint(const RobotRecording& robot);

  std::filesystem::path dir_;
  bool reuse_ = false;
  std::vector<std::string> reused_;
  std::map<std::string, std::string> fingerprints_;  ///< by robot id
  mutable double seconds_ = 0;
};

}  // namespace mm::pipeline
