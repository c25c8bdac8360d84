#include "multimesh/synth/split.h"

#include <algorithm>
#include <cstdio>
#include <sstream>

#include "multimesh/data/error.h"
#include "multimesh/data/io.h"
#include "multimesh/data/progress.h"
#include "multimesh/data/sequence.h"
#include "multimesh/data/undistortion.h"
#include "multimesh/synth/random.h"
#include "multimesh/synth/synthetic_dataset.h"

namespace fs = std::filesystem;

namespace mm::synth {
namespace {

/// Where a relative image path of the source lives, for the symbolic link: its first folder.
std::string image_folder(const std::vector<ImageEntry>& list, const fs::path& file) {
  if (list.empty()) throw InputError(file, "no images listed");
  const fs::path first = fs::path(list.front().relative_path).parent_path();
  for (const ImageEntry& e : list) {
    if (fs::path(e.relative_path).parent_path() != first) {
      throw InputError(file, "images in more than one folder; split needs them in one");
    }
  }
  if (first.empty() || first.is_absolute() || first.has_parent_path()) {
    throw InputError(file, "images must sit in one sub-folder (as depth/ in the TUM layout)");
  }
  return first.string();
}

void link_folder(const fs::path& target, const fs::path& link) {
  std::error_code ec;
  if (fs::is_symlink(link, ec) || fs::exists(link, ec)) fs::remove(link, ec);
  fs::create_directory_symlink(fs::canonical(target), link, ec);
  if (ec) throw OutputError(link, "cannot create the symbolic link: " + ec.message());
}

void write_list(const fs::path& file, const std::vector<ImageEntry>& entries, std::size_t begin,
                std::size_t end) {
  std::ostringstream s;
  s << "# a segment of the source recording (images through a symbolic link)\n";
  for (std::size_t i = begin; i < end; ++i) {
    char stamp[64];
    std::snprintf(stamp, sizeof stamp, "%.9f ", entries[i].timestamp);
    s << stamp << entries[i].relative_path << '\n';
  }
  write_text_file_atomically(file, s.str());
}

}  // namespace

SplitSummary split_dataset(const fs::path& source, const fs::path& out_dir, const SplitOptions& o) {
  if (o.robots < 1 || o.robots > 26) throw InputError("--robots must be between 1 and 26");
  const DatasetManifest manifest = load_dataset(source);
  if (manifest.robots.empty()) throw InputError(manifest.manifest_path, "no robots");
  if (o.source_robot.empty() && manifest.robots.size() > 1) {
    throw InputError(manifest.manifest_path, "several robots: choose one with --robot");
  }
  const RobotRecording& robot =
      o.source_robot.empty() ? manifest.robots.front() : manifest.robot(o.source_robot);
  if (!robot.groundtruth) {
    throw InputError(manifest.manifest_path, "robot '" + robot.id + "' has no groundtruth");
  }
  const Trajectory gt = read_tum_trajectory(*robot.groundtruth);
  const fs::path depth_file = robot.sequence_dir / "depth.txt";
  const fs::path rgb_file = robot.sequence_dir / "rgb.txt";
  const std::vector<ImageEntry> all_depth = read_image_list(depth_file);
  const bool has_rgb = fs::exists(rgb_file);
  const std::vector<ImageEntry> rgb =
      has_rgb ? read_image_list(rgb_file) : std::vector<ImageEntry>{};

  // Only frames with a ground-truth pose can get odometry and closures.
  std::vector<ImageEntry> depth;
  std::vector<Pose> poses;
  for (const ImageEntry& e : all_depth) {
    if (const auto pose = gt.at(e.timestamp)) {
      depth.push_back(e);
      poses.push_back(*pose);
    }
  }
  const std::size_t n = depth.size();
  if (n < std::size_t(o.robots) * 2) {
    throw InputError(depth_file, std::to_string(n) +
                                     " frames with a ground-truth pose: too few for " +
                                     std::to_string(o.robots) + " robots");
  }
  const std::string depth_folder = image_folder(depth, depth_file);
  const std::string rgb_folder = has_rgb ? image_folder(rgb, rgb_file) : "";

  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (ec) throw OutputError(out_dir, "cannot create the folder: " + ec.message());
  fs::remove(out_dir / "dataset.yaml", ec);

  SplitSummary summary;
  std::vector<ViewSample> views;
  std::vector<std::string> ids;
  Progress progress("split: reading keyframes",
                    o.with_closures ? (n + o.keyframe_every - 1) / o.keyframe_every : 0);
  for (int r = 0; r < o.robots; ++r) {
    const std::string id = robot_id(r);
    ids.push_back(id);
    const std::size_t begin = n * std::size_t(r) / std::size_t(o.robots);
    const std::size_t end =
        std::min(n, n * std::size_t(r + 1) / std::size_t(o.robots) + o.overlap_frames);
    const fs::path dir = out_dir / ("robot_" + id);
    fs::create_directories(dir, ec);
    if (ec) throw OutputError(dir, "cannot create the folder: " + ec.message());
    link_folder(robot.sequence_dir / depth_folder, dir / depth_folder);
    write_list(dir / "depth.txt", depth, begin, end);
    if (has_rgb) {
      if (rgb_folder != depth_folder)
        link_folder(robot.sequence_dir / rgb_folder, dir / rgb_folder);
      // Colour entries within the segment's time span (plus the association tolerance).
      const double t0 = depth[begin].timestamp - 0.02, t1 = depth[end - 1].timestamp + 0.02;
      std::size_t rb = 0, re = 0;
      while (rb < rgb.size() && rgb[rb].timestamp < t0) ++rb;
      re = rb;
      while (re < rgb.size() && rgb[re].timestamp <= t1) ++re;
      write_list(dir / "rgb.txt", rgb, rb, re);
    }
    std::vector<StampedPose> segment;
    for (std::size_t i = begin; i < end; ++i) segment.push_back({depth[i].timestamp, poses[i]});
    const Trajectory segment_gt(segment);
    write_tum_trajectory(dir / "groundtruth.txt", segment_gt);
    if (o.with_odometry) {
      write_tum_trajectory(dir / "odometry.txt",
                           simulate_odometry(segment_gt, o.drift, derive_seed(o.seed, 1000 + r)));
      write_tum_trajectory(dir / "T_world_odom.txt", Trajectory({segment.front()}));
    }
    summary.frames_per_robot.push_back(end - begin);

    for (std::size_t i = begin; o.with_closures && i < end; i += o.keyframe_every) {
      const DepthImage d = read_depth_frame(robot, depth[i].relative_path);
      if (d.width != robot.camera.width || d.height != robot.camera.height) {
        throw InputError(robot.sequence_dir / depth[i].relative_path,
                         "depth image size differs from the camera's");
      }
      views.push_back(
          make_view_sample(id, i - begin, depth[i].timestamp, poses[i], robot.camera, d, 8));
      progress.advance();
    }
  }
  progress.finish();
  if (o.with_closures) {
    const std::vector<TruthClosure> closures =
        make_loop_closures(views, o.closures, derive_seed(o.seed, 2000));
    for (const TruthClosure& c : closures)
      (c.inlier ? summary.inlier_closures : summary.outlier_closures)++;
    write_closures(out_dir, closures);
  }
  write_manifest(out_dir, manifest.name + "_split_" + std::to_string(o.robots), robot.camera, ids,
                 ManifestParts{o.with_odometry, o.with_closures, false});
  return summary;
}

}  // namespace mm::synth
