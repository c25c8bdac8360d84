// The stage cache of `run --resume` (stage_cache.h): keys, and each stage's files in OUT/stages/.

#include "stage_cache.h"

#include <spdlog/spdlog.h>
#include <xxhash.h>

#include <cassert>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/odometry_stats.h"
#include "multimesh/data/sequence.h"
#include "multimesh/data/stopwatch.h"
#include "outputs.h"

namespace mm::pipeline {
namespace fs = std::filesystem;
using nlohmann::json;

// Bumped when a stored stage's layout or meaning changes, so that older files are not reused.
constexpr std::uint64_t kStageCacheVersion = 2;

StageKey::StageKey() : state_(XXH3_createState()) {
  XXH3_64bits_reset(static_cast<XXH3_state_t*>(state_));
  add(kStageCacheVersion);
}

StageKey::~StageKey() { XXH3_freeState(static_cast<XXH3_state_t*>(state_)); }

void StageKey::add_bytes(const void* data, std::size_t size) {
  XXH3_64bits_update(static_cast<XXH3_state_t*>(state_), data, size);
}

StageKey& StageKey::add(const std::string& text) {
  add(static_cast<std::uint64_t>(text.size()));  // so that "ab"+"c" and "a"+"bc" differ
  add_bytes(text.data(), text.size());
  return *this;
}

StageKey& StageKey::add(double value) {
  add_bytes(&value, sizeof value);
  return *this;
}

StageKey& StageKey::add(std::uint64_t value) {
  add_bytes(&value, sizeof value);
  return *this;
}

StageKey& StageKey::add(const Trajectory& poses) {
  add(static_cast<std::uint64_t>(poses.size()));
  for (const StampedPose& p : poses.poses()) {
    add(p.timestamp);
    add_bytes(p.pose.matrix().data(), 16 * sizeof(double));
  }
  return *this;
}

StageKey& StageKey::add(const std::vector<double>& values) {
  add(static_cast<std::uint64_t>(values.size()));
  add_bytes(values.data(), values.size() * sizeof(double));
  return *this;
}

StageKey& StageKey::add(const PinholeCamera& camera) {
  add(static_cast<std::uint64_t>(camera.width)).add(static_cast<std::uint64_t>(camera.height));
  add(camera.fx).add(camera.fy).add(camera.cx).add(camera.cy).add(camera.depth_scale);
  // The images every stage sees are undistorted with these.
  for (double c : camera.distortion) add(c);
  return *this;
}

StageKey& StageKey::add_file(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) return add(std::string("missing ") + file.string());
  std::vector<char> buffer(1 << 20);
  std::uint64_t size = 0;
  while (in) {
    in.read(buffer.data(), static_cast<std::streamsize>(buffer.size()));
    const auto got = static_cast<std::size_t>(in.gcount());
    add_bytes(buffer.data(), got);
    size += got;
  }
  return add(size);
}

std::string StageKey::hex() const {
  char text[17];
  std::snprintf(text, sizeof text, "%016llx",
                static_cast<unsigned long long>(
                    XXH3_64bits_digest(static_cast<const XXH3_state_t*>(state_))));
  return text;
}

std::string recording_fingerprint(const RobotRecording& robot) {
  StageKey key;
  key.add(robot.camera);
  for (const char* list : {"depth.txt", "rgb.txt"}) {
    const fs::path file = robot.sequence_dir / list;
    key.add_file(file);
    std::error_code ec;
    if (!fs::is_regular_file(file, ec)) continue;
    for (const ImageEntry& entry : read_image_list(file)) {
      key.add_file(robot.sequence_dir / entry.relative_path);
    }
  }
  return key.hex();
}

namespace {

/// Adds its lifetime's seconds to a total.
class AddSecondsTo {
 public:
  explicit AddSecondsTo(double& total) : total_(total) {}
  ~AddSecondsTo() { total_ += watch_.seconds(); }
  AddSecondsTo(const AddSecondsTo&) = delete;
  AddSecondsTo& operator=(const AddSecondsTo&) = delete;

 private:
  double& total_;
  Stopwatch watch_;
};

std::string file_hash(const fs::path& file) {
  StageKey key;
  key.add_file(file);
  return key.hex();
}

json poses_json(const Trajectory& trajectory) {
  json poses = json::array();
  for (const StampedPose& p : trajectory.poses()) {
    json row = json::array({p.timestamp});
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) row.push_back(p.pose.matrix()(r, c));
    }
    poses.push_back(std::move(row));
  }
  return poses;
}

Trajectory poses_from_json(const json& poses) {
  std::vector<StampedPose> out;
  for (const json& row : poses) {
    StampedPose p;
    p.timestamp = row.at(0).get<double>();
    p.pose = Pose::Identity();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) p.pose.matrix()(r, c) = row.at(1 + 4 * r + c).get<double>();
    }
    out.push_back(p);
  }
  return Trajectory(std::move(out));
}

json frame_counts_json(const FrameCounts& f) {
  return {{"visited", f.visited},
          {"fused", f.fused},
          {"no_pose", f.no_pose},
          {"unreadable", f.unreadable},
          {"non_finite_pose", f.non_finite_pose},
          {"no_depth_in_range", f.no_depth_in_range},
          {"without_color", f.without_color}};
}

FrameCounts frame_counts_from_json(const json& j) {
  FrameCounts f;
  f.visited = j.at("visited").get<std::size_t>();
  f.fused = j.at("fused").get<std::size_t>();
  f.no_pose = j.at("no_pose").get<std::size_t>();
  f.unreadable = j.at("unreadable").get<std::size_t>();
  f.non_finite_pose = j.at("non_finite_pose").get<std::size_t>();
  f.no_depth_in_range = j.at("no_depth_in_range").get<std::size_t>();
  f.without_color = j.at("without_color").get<std::size_t>();
  return f;
}

json submaps_json(const std::vector<Submap>& submaps) {
  json out = json::array();
  for (const Submap& s : submaps) {
    out.push_back({s.first_stamp, s.last_stamp, s.first_vertex, s.end_vertex, s.first_triangle,
                   s.end_triangle});
  }
  return out;
}

std::vector<Submap> submaps_from_json(const json& j) {
  std::vector<Submap> out;
  for (const json& s : j) {
    out.push_back({s.at(0).get<double>(), s.at(1).get<double>(), s.at(2).get<std::size_t>(),
                   s.at(3).get<std::size_t>(), s.at(4).get<std::size_t>(),
                   s.at(5).get<std::size_t>()});
  }
  return out;
}

/// The description file of a stage if it holds `key`; empty otherwise (none, another key, or
/// unreadable: a file of an older or killed run is simply not reused).
std::optional<json> description_with_key(const fs::path& file, const std::string& key) {
  std::ifstream in(file);
  if (!in) return std::nullopt;
  json j = json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (!j.is_object() || !j.contains("key") || j["key"] != key) return std::nullopt;
  return j;
}

}  // namespace

StageCache::StageCache(fs::path dir, bool reuse) : dir_(std::move(dir)), reuse_(reuse) {}

const std::string& StageCache::fingerprint(const RobotRecording& robot) {
  auto it = fingerprints_.find(robot.id);
  if (it == fingerprints_.end()) {
    const AddSecondsTo timing(seconds_);
    it = fingerprints_.emplace(robot.id, recording_fingerprint(robot)).first;
  }
  return it->second;
}

std::string StageCache::odometry_key(const RobotRecording& robot, const PipelineConfig& config,
                                     const Trajectory* prior) {
  StageKey key;
  key.add(std::string("odometry")).add(fingerprint(robot));
  if (prior) key.add(std::string("prior")).add(*prior);
  return key.add(config_values_under(config, "frontend.tracking_")).hex();
}

std::string StageCache::fusion_key(const RobotRecording& robot, const std::string& stage,
                                   const Trajectory& poses,
                                   const std::vector<double>& segment_starts,
                                   const PipelineConfig& config) {
  const std::string& recording = fingerprint(robot);
  const AddSecondsTo timing(seconds_);
  StageKey key;
  key.add(stage).add(recording).add(poses).add(segment_starts);
  return key.add(config_values_under(config, "fusion.")).hex();
}

fs::path StageCache::file(const std::string& robot, const std::string& stage,
                          const char* extension) const {
  return dir_ / robot / (stage + extension);
}

void StageCache::note_reused(const std::string& robot, const std::string& stage) {
  reused_.push_back(stage + " " + robot);
  spdlog::info("{}: {} reused from {} (its inputs and settings are unchanged)", robot, stage,
               (dir_ / robot).string());
}

std::optional<odometry::OdometryResult> StageCache::load_odometry(const std::string& robot,
                                                                  const std::string& key) {
  if (!reuse_) return std::nullopt;
  const AddSecondsTo timing(seconds_);
  const auto description = description_with_key(file(robot, "odometry", ".json"), key);
  if (!description) return std::nullopt;
  const fs::path stats_file = file(robot, "odometry_stats", ".json");
  try {
    if (file_hash(stats_file) != description->at("stats_hash")) return std::nullopt;
    odometry::OdometryResult result;
    result.trajectory = poses_from_json(description->at("poses"));
    OdometryStats stats = read_odometry_stats(stats_file);
    if (stats.robots.size() != 1) return std::nullopt;
    result.stats = std::move(stats.robots.front());
    note_reused(robot, "odometry");
    return result;
  } catch (const std::exception& e) {  // a damaged file: the stage runs again
    spdlog::warn("robot {}: the stored odometry in {} is not used: {}", robot, dir_.string(),
                 e.what());
    return std::nullopt;
  }
}

void StageCache::store_odometry(const std::string& robot, const std::string& key,
                                const odometry::OdometryResult& result) const {
  const AddSecondsTo timing(seconds_);
  create_folder(dir_ / robot);
  const fs::path stats_file = file(robot, "odometry_stats", ".json");
  write_odometry_stats(stats_file, OdometryStats{"", {result.stats}});
  const json description = {{"key", key},
                            {"stats_hash", file_hash(stats_file)},
                            {"poses", poses_json(result.trajectory)}};
  write_text_file_atomically(file(robot, "odometry", ".json"), description.dump());
}

std::optional<FusedMap> StageCache::load_fused_map(const std::string& robot,
                                                   const std::string& stage,
                                                   const std::string& key) {
  if (!reuse_) return std::nullopt;
  const AddSecondsTo timing(seconds_);
  const auto description = description_with_key(file(robot, stage, ".json"), key);
  if (!description) return std::nullopt;
  const fs::path mesh_file = file(robot, stage, ".ply");
  try {
    FusedMap map;
    map.submaps = submaps_from_json(description->at("submaps"));
    if (description->contains("submap_hashes")) {
      map.submap_folder = submap_folder(robot, stage);
      const auto hashes = description->at("submap_hashes").get<std::vector<std::string>>();
      if (hashes.size() != map.submaps.size()) return std::nullopt;
      for (std::size_t k = 0; k < hashes.size(); ++k) {
        if (file_hash(submap_file(map.submap_folder, k)) != hashes[k]) return std::nullopt;
      }
    } else {
      if (file_hash(mesh_file) != description->at("mesh_hash")) return std::nullopt;
      map.mesh = read_mesh(mesh_file);
    }
    map.fused_stamps = description->at("fused_stamps").get<std::vector<double>>();
    map.frames = frame_counts_from_json(description->at("frames"));
    map.active_voxels = description->at("active_voxels").get<std::size_t>();
    map.blocks = description->at("blocks").get<std::size_t>();
    map.memory_bytes = description->at("memory_bytes").get<std::size_t>();
    map.read_wait_seconds = description->at("read_wait_seconds").get<double>();
    map.integrate_seconds = description->at("integrate_seconds").get<double>();
    map.mesh_seconds = description->at("mesh_seconds").get<double>();
    note_reused(robot, stage);
    return map;
  } catch (const std::exception& e) {  // a damaged file: the stage runs again
    spdlog::warn("robot {}: the stored {} in {} is not used: {}", robot, stage, dir_.string(),
                 e.what());
    return std::nullopt;
  }
}

void StageCache::store_fused_map(const std::string& robot, const std::string& stage,
                                 const std::string& key, const FusedMap& map) const {
  const AddSecondsTo timing(seconds_);
  create_folder(dir_ / robot);
  json description = {{"key", key},
                      {"submaps", submaps_json(map.submaps)},
                      {"fused_stamps", map.fused_stamps},
                      {"frames", frame_counts_json(map.frames)},
                      {"active_voxels", map.active_voxels},
                      {"blocks", map.blocks},
                      {"memory_bytes", map.memory_bytes},
                      {"read_wait_seconds", map.read_wait_seconds},
                      {"integrate_seconds", map.integrate_seconds},
                      {"mesh_seconds", map.mesh_seconds}};
  if (map.submap_folder.empty()) {
    const fs::path mesh_file = file(robot, stage, ".ply");
    write_mesh(mesh_file, map.mesh);
    description["mesh_hash"] = file_hash(mesh_file);
  } else {
    // Streamed sub-maps are already where a resumed run looks for them: only their hashes.
    assert(map.submap_folder == submap_folder(robot, stage));
    std::vector<std::string> hashes;
    for (std::size_t k = 0; k < map.submaps.size(); ++k) {
      hashes.push_back(file_hash(submap_file(map.submap_folder, k)));
    }
    description["submap_hashes"] = hashes;
  }
  write_text_file_atomically(file(robot, stage, ".json"), description.dump());
}

fs::path StageCache::submap_folder(const std::string& robot, const std::string& stage) const {
  return dir_ / robot / (stage + "_submaps");
}

void StageCache::remove() const {
  std::error_code ec;
  fs::remove_all(dir_, ec);
  if (ec) spdlog::warn("{}: could not remove the stored stages: {}", dir_.string(), ec.message());
}

}  // namespace mm::pipeline
