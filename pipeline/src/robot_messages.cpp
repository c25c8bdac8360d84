// The messages of robot_messages.h: each field in a fixed order, vectors and strings after their
// length.

#include "robot_messages.h"

#include <cassert>
#include <fstream>
#include <iterator>
#include <type_traits>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/odometry_stats.h"
#include "outputs.h"

namespace mm::pipeline {
namespace fs = std::filesystem;

namespace {

void put_trajectory(MessageWriter& m, const Trajectory& t) {
  m.put<std::uint64_t>(t.size());
  for (const StampedPose& p : t.poses()) {
    m.put(p.timestamp);
    m.put_array(p.pose.matrix().data(), 16);
  }
  m.put_vector(t.segment_starts());
}

Trajectory get_trajectory(MessageReader& m) {
  std::vector<StampedPose> poses(m.get<std::uint64_t>());
  for (StampedPose& p : poses) {
    p.timestamp = m.get<double>();
    m.get_array(p.pose.matrix().data(), 16);
  }
  Trajectory t(std::move(poses));
  t.set_segment_starts(m.get_vector<std::vector<double>>());
  return t;
}

void put_optional_trajectory(MessageWriter& m, const std::optional<Trajectory>& t) {
  m.put<std::uint8_t>(t.has_value());
  if (t) put_trajectory(m, *t);
}

std::optional<Trajectory> get_optional_trajectory(MessageReader& m) {
  if (m.get<std::uint8_t>() == 0) return std::nullopt;
  return get_trajectory(m);
}

std::string file_bytes(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw OutputError(file, "cannot read back the sub-map just written");
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

}  // namespace

void put_odometry(MessageWriter& m, const odometry::OdometryResult& odometry) {
  put_trajectory(m, odometry.trajectory);
  m.put_string(robot_odometry_stats_text(odometry.stats));
}

odometry::OdometryResult get_odometry(MessageReader& m, const std::string& robot) {
  odometry::OdometryResult odometry;
  odometry.trajectory = get_trajectory(m);
  odometry.stats =
      robot_odometry_stats_from_text(m.get_string(), "the tracking stats of robot '" + robot + "'");
  return odometry;
}

void put_robot_input(MessageWriter& m, const RobotInput& robot) {
  put_trajectory(m, robot.odometry);
  put_optional_trajectory(m, robot.prior_odometry);
  put_optional_trajectory(m, robot.truth);
  put_trajectory(m, robot.frames_odometry);
  m.put_string(robot.odometry_source);
  m.put_vector(robot.segment_starts);
  m.put<std::uint8_t>(robot.tracking.has_value());
  if (robot.tracking) m.put_string(robot_odometry_stats_text(*robot.tracking));
}

void get_robot_input(MessageReader& m, RobotInput& robot) {
  robot.odometry = get_trajectory(m);
  robot.prior_odometry = get_optional_trajectory(m);
  robot.truth = get_optional_trajectory(m);
  robot.frames_odometry = get_trajectory(m);
  robot.odometry_source = m.get_string();
  robot.segment_starts = m.get_vector<std::vector<double>>();
  robot.tracking.reset();
  if (m.get<std::uint8_t>() != 0) {
    robot.tracking = robot_odometry_stats_from_text(
        m.get_string(), "the tracking stats of robot '" + robot.recording.id + "'");
  }
}

void put_fused_map(MessageWriter& m, const FusedMap& map) {
  static_assert(std::is_trivially_copyable_v<Submap> && std::is_trivially_copyable_v<FrameCounts>);
  assert(!map.submap_folder.empty());
  m.put_vector(map.submaps);
  m.put_vector(map.fused_stamps);
  m.put(map.frames);
  m.put<std::uint64_t>(map.active_voxels);
  m.put<std::uint64_t>(map.blocks);
  m.put<std::uint64_t>(map.memory_bytes);
  m.put(map.read_wait_seconds);
  m.put(map.integrate_seconds);
  m.put(map.mesh_seconds);
  for (std::size_t k = 0; k < map.submaps.size(); ++k) {
    m.put_string(file_bytes(submap_file(map.submap_folder, k)));
  }
}

FusedMap get_fused_map(MessageReader& m, const fs::path& submap_folder) {
  FusedMap map;
  map.submap_folder = submap_folder;
  map.submaps = m.get_vector<std::vector<Submap>>();
  map.fused_stamps = m.get_vector<std::vector<double>>();
  map.frames = m.get<FrameCounts>();
  map.active_voxels = m.get<std::uint64_t>();
  map.blocks = m.get<std::uint64_t>();
  map.memory_bytes = m.get<std::uint64_t>();
  map.read_wait_seconds = m.get<double>();
  map.integrate_seconds = m.get<double>();
  map.mesh_seconds = m.get<double>();
  make_empty_folder(submap_folder);
  for (std::size_t k = 0; k < map.submaps.size(); ++k) {
    write_text_file_atomically(submap_file(submap_folder, k), m.get_string());
  }
  return map;
}

void put_stage_times(MessageWriter& m, const StageTimes& times) {
  m.put<std::uint64_t>(times.all().size());
  for (const auto& [stage, seconds] : times.all()) {
    m.put_string(stage);
    m.put(seconds);
  }
}

void add_stage_times(MessageReader& m, StageTimes& times) {
  const auto stages = m.get<std::uint64_t>();
  for (std::uint64_t s = 0; s < stages; ++s) {
    const std::string stage = m.get_string();
    times.add(stage, m.get<double>());
  }
}

}  // namespace mm::pipeline
