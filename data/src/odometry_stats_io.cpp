// odometry_stats.json (docs/odometry.md): the per-frame tracking quality and the segments of each
// robot's RGB-D odometry, as nlohmann-json writes and reads it.

#include <fstream>
#include <nlohmann/json.hpp>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/odometry_stats.h"

namespace mm {
namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr int kFormatVersion = 1;

struct FailureName {
  TrackingFailure failure;
  const char* name;
};
constexpr FailureName kFailureNames[] = {{TrackingFailure::kNone, "none"},
                                         {TrackingFailure::kNoDepth, "no_depth"},
                                         {TrackingFailure::kTooFewInliers, "too_few_inliers"},
                                         {TrackingFailure::kLargeResidual, "large_residual"},
                                         {TrackingFailure::kJump, "jump"}};

json frame_json(const FrameTrackingQuality& q) {
  return {{"frame", q.frame_index},
          {"stamp", q.timestamp},
          {"segment", q.segment},
          {"keyframe", q.keyframe},
          {"in_trajectory", q.in_trajectory},
          {"repeated", q.repeated},
          {"from_prior", q.from_prior},
          {"failure", tracking_failure_name(q.failure)},
          {"samples", q.samples},
          {"inliers", q.inliers},
          {"inlier_fraction", q.inlier_fraction},
          {"geometric_rms_m", q.geometric_rms_m},
          {"photometric_rms", q.photometric_rms},
          {"conditioning", q.conditioning},
          {"geometric_conditioning", q.geometric_conditioning},
          {"iterations", q.iterations}};
}

json segment_json(const OdometrySegment& s) {
  return {{"first_frame", s.first_frame},
          {"last_frame", s.last_frame},
          {"first_stamp", s.first_stamp},
          {"last_stamp", s.last_stamp},
          {"frames", s.frames}};
}

json break_json(const TrackingBreak& b) {
  return {{"first_frame", b.first_frame},
          {"first_stamp", b.first_stamp},
          {"frames_missing", b.frames_missing},
          {"bridged", b.bridged},
          {"how", b.how}};
}

json robot_json(const RobotOdometryStats& r) {
  json j = {{"robot", r.robot},
            {"frames", r.frames},
            {"failures", r.failures},
            {"seconds", r.seconds},
            {"segments", json::array()},
            {"frame_quality", json::array()},
            {"colour_use", r.colour_use},
            {"colour_pull_median", r.colour_pull_median},
            {"repeated_frames", r.repeated_frames},
            {"unreadable_frames", r.unreadable_frames},
            {"breaks", json::array()}};
  for (const OdometrySegment& s : r.segments) j["segments"].push_back(segment_json(s));
  for (const TrackingBreak& b : r.breaks) j["breaks"].push_back(break_json(b));
  for (const FrameTrackingQuality& q : r.frame_quality) j["frame_quality"].push_back(frame_json(q));
  return j;
}

// Reads one field, naming where it is missing or of the wrong type.
template <typename T>
T field(const json& j, const char* key, const std::string& where) {
  const auto it = j.find(key);
  if (it == j.end()) throw InputError(where + ": missing field \"" + key + "\"");
  try {
    return it->get<T>();
  } catch (const json::exception&) {
    throw InputError(where + ": field \"" + key + "\" has the wrong type");
  }
}

FrameTrackingQuality read_frame(const json& j, const std::string& where) {
  FrameTrackingQuality q;
  q.frame_index = field<std::size_t>(j, "frame", where);
  const std::string at = where + ", frame " + std::to_string(q.frame_index);
  q.timestamp = field<double>(j, "stamp", at);
  q.segment = field<std::size_t>(j, "segment", at);
  q.keyframe = field<bool>(j, "keyframe", at);
  q.in_trajectory = field<bool>(j, "in_trajectory", at);
  if (j.contains("repeated")) q.repeated = field<bool>(j, "repeated", at);        // added later
  if (j.contains("from_prior")) q.from_prior = field<bool>(j, "from_prior", at);  // added later
  q.failure = tracking_failure_from_name(field<std::string>(j, "failure", at), at);
  q.samples = field<std::size_t>(j, "samples", at);
  q.inliers = field<std::size_t>(j, "inliers", at);
  q.inlier_fraction = field<double>(j, "inlier_fraction", at);
  q.geometric_rms_m = field<double>(j, "geometric_rms_m", at);
  q.photometric_rms = field<double>(j, "photometric_rms", at);
  q.conditioning = field<double>(j, "conditioning", at);
  q.geometric_conditioning = field<double>(j, "geometric_conditioning", at);
  q.iterations = field<int>(j, "iterations", at);
  return q;
}

OdometrySegment read_segment(const json& j, const std::string& where) {
  OdometrySegment s;
  s.first_frame = field<std::size_t>(j, "first_frame", where);
  s.last_frame = field<std::size_t>(j, "last_frame", where);
  s.first_stamp = field<double>(j, "first_stamp", where);
  s.last_stamp = field<double>(j, "last_stamp", where);
  s.frames = field<std::size_t>(j, "frames", where);
  return s;
}

TrackingBreak read_break(const json& j, const std::string& where) {
  TrackingBreak b;
  b.first_frame = field<std::size_t>(j, "first_frame", where);
  const std::string at = where + ", break at frame " + std::to_string(b.first_frame);
  b.first_stamp = field<double>(j, "first_stamp", at);
  b.frames_missing = field<std::size_t>(j, "frames_missing", at);
  b.bridged = field<bool>(j, "bridged", at);
  b.how = field<std::string>(j, "how", at);
  if (b.how != "constant_velocity" && b.how != "odometry_prior" && b.how != "none") {
    throw InputError(at + ": how is '" + b.how +
                     "', not constant_velocity, odometry_prior or none");
  }
  return b;
}

RobotOdometryStats read_robot(const json& j, const std::string& where) {
  RobotOdometryStats r;
  r.robot = field<std::string>(j, "robot", where);
  const std::string at = where + ", robot " + r.robot;
  r.frames = field<std::size_t>(j, "frames", at);
  r.failures = field<std::size_t>(j, "failures", at);
  r.seconds = field<double>(j, "seconds", at);
  // Added after version 1's first files: optional, so that those still read.
  if (j.contains("colour_use")) {
    r.colour_use = field<std::string>(j, "colour_use", at);
    if (r.colour_use != "all_directions" && r.colour_use != "degenerate_directions" &&
        r.colour_use != "none") {
      throw InputError(at + ": colour_use is '" + r.colour_use +
                       "', not all_directions, degenerate_directions or none");
    }
  }
  if (j.contains("colour_pull_median")) {
    r.colour_pull_median = field<double>(j, "colour_pull_median", at);
  }
  if (j.contains("unreadable_frames")) {  // added later
    r.unreadable_frames = field<std::size_t>(j, "unreadable_frames", at);
  }
  if (j.contains("repeated_frames")) {
    r.repeated_frames = field<std::size_t>(j, "repeated_frames", at);
  }
  for (const json& s : field<json>(j, "segments", at)) r.segments.push_back(read_segment(s, at));
  if (j.contains("breaks")) {  // added later: optional
    for (const json& b : field<json>(j, "breaks", at)) r.breaks.push_back(read_break(b, at));
  }
  for (const json& q : field<json>(j, "frame_quality", at)) {
    r.frame_quality.push_back(read_frame(q, at));
  }
  return r;
}

}  // namespace

const char* tracking_failure_name(TrackingFailure failure) {
  for (const FailureName& f : kFailureNames) {
    if (f.failure == failure) return f.name;
  }
  return "none";
}

TrackingFailure tracking_failure_from_name(const std::string& name, const std::string& context) {
  for (const FailureName& f : kFailureNames) {
    if (name == f.name) return f.failure;
  }
  throw InputError(context + ": unknown tracking failure \"" + name +
                   "\" (none, no_depth, too_few_inliers, large_residual, jump)");
}

std::string robot_odometry_stats_text(const RobotOdometryStats& stats) {
  return robot_json(stats).dump();
}

RobotOdometryStats robot_odometry_stats_from_text(const std::string& text,
                                                  const std::string& where) {
  const json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) throw InputError(where + ": not valid JSON");
  return read_robot(j, where);
}

void write_odometry_stats(const fs::path& file, const OdometryStats& stats) {
  json j = {{"format", "multimesh odometry_stats"},
            {"version", kFormatVersion},
            {"dataset", stats.dataset},
            {"robots", json::array()}};
  for (const RobotOdometryStats& r : stats.robots) j["robots"].push_back(robot_json(r));
  write_text_file_atomically(file, j.dump(1) + "\n");
}

OdometryStats read_odometry_stats(const fs::path& file) {
  std::ifstream in(file);
  if (!in) throw InputError(file, "cannot open the odometry stats file");
  json j;
  try {
    j = json::parse(in);
  } catch (const json::parse_error& e) {
    throw InputError(file, std::string("not valid JSON: ") + e.what());
  }
  const std::string where = file.string();
  if (field<int>(j, "version", where) != kFormatVersion) {
    throw InputError(file, "odometry stats version " + std::to_string(j["version"].get<int>()) +
                               ", this program reads version " + std::to_string(kFormatVersion));
  }
  OdometryStats stats;
  stats.dataset = field<std::string>(j, "dataset", where);
  for (const json& r : field<json>(j, "robots", where))
    stats.robots.push_back(read_robot(r, where));
  return stats;
}

}  // namespace mm
