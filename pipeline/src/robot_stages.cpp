#include "multimesh/pipeline/robot_stages.h"

#include <algorithm>
#include <chrono>

#include "multimesh/data/progress.h"
#include "multimesh/data/sequence.h"
#include "multimesh/meshing/marching_cubes.h"
#include "multimesh/tsdf/tsdf_volume.h"

namespace mm::pipeline {
namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

}  // namespace

FusedMap fuse_robot(const RobotRecording& robot, const Trajectory& poses,
                    const FusionConfig& config, const std::string& label) {
  FusedMap out;
  SequenceReader::Options reader_options;
  reader_options.load_color = config.tsdf.integrate_color;
  reader_options.every = config.every;
  reader_options.max_frames = config.max_frames;
  SequenceReader reader(robot, poses, reader_options);
  tsdf::TsdfVolume volume(config.tsdf);
  const auto start = Clock::now();
  {
    Progress progress(label, reader.frames_to_visit());
    Frame frame;
    while (reader.next(frame)) {
      const ColorImage* color =
          frame.color && frame.color->width == frame.depth.width ? &*frame.color : nullptr;
      volume.integrate(frame.depth, color, robot.camera, frame.T_world_camera);
      out.fused_stamps.push_back(frame.timestamp);
      progress.advance();
    }
    progress.finish();
  }
  out.integrate_seconds = seconds_since(start);
  out.frames_skipped = reader.frames_skipped();
  out.active_voxels = volume.active_voxels();
  out.memory_bytes = volume.memory_bytes();
  const auto mesh_start = Clock::now();
  meshing::MeshingOptions meshing_options;
  meshing_options.min_weight = static_cast<float>(config.min_weight);
  meshing_options.colors = config.tsdf.integrate_color;
  out.mesh = meshing::extract_mesh(volume, meshing_options);
  out.mesh_seconds = seconds_since(mesh_start);
  return out;
}

Trajectory poses_at_depth_stamps(const RobotRecording& robot, const Trajectory& trajectory) {
  std::vector<StampedPose> poses;
  for (const ImageEntry& e : read_image_list(robot.sequence_dir / "depth.txt")) {
    if (auto p = trajectory.at(e.timestamp)) poses.push_back({e.timestamp, *p});
  }
  return Trajectory(std::move(poses));
}

std::vector<double> choose_keyframes(const Trajectory& odometry,
                                     const std::vector<double>& fused_stamps,
                                     const deform::KeyframeSelection& selection) {
  std::vector<StampedPose> poses;
  for (double s : fused_stamps) {
    if (auto p = odometry.at(s)) poses.push_back({s, *p});
  }
  const Trajectory fused(poses);
  std::vector<double> stamps;
  for (std::size_t i : deform::select_keyframes(fused, selection)) {
    stamps.push_back(fused.poses()[i].timestamp);
  }
  return stamps;
}

DeformedMap deform_robot(const TriangleMesh& mesh_odometry,
                         const std::vector<deform::Keyframe>& keyframes,
                         const PinholeCamera& camera, const deform::DeformationOptions& options) {
  DeformedMap out;
  const auto start = Clock::now();
  out.mesh = deform::correct_mesh(mesh_odometry, keyframes, camera, options, &out.stats);
  out.seconds = seconds_since(start);
  return out;
}

}  // namespace mm::pipeline
