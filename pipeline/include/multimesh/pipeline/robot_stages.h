#pragma once
// The stages of one robot, each a function of that robot's data alone (robots meet only in the
// back end), so that one process per robot would give the same result: fusion and meshing in a
// chosen trajectory's frame, keyframe choice, and deformation onto the optimised trajectory.

#include <cstddef>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "multimesh/data/dataset.h"
#include "multimesh/data/frame.h"
#include "multimesh/data/mesh.h"
#include "multimesh/data/trajectory.h"
#include "multimesh/deform/deformation_graph.h"
#include "multimesh/pipeline/config.h"

namespace mm::pipeline {

/// One sub-map: a run of consecutive fused frames with its own TSDF, and the part of the robot's
/// mesh marching cubes made of it.
struct Submap {
  double first_stamp = 0;  ///< depth stamps of its first and last fused frames
  double last_stamp = 0;
  /// Its vertices and triangles in the sub-maps' meshes one after the other (whole_mesh):
  /// [first, end).
  std::size_t first_vertex = 0;
  std::size_t end_vertex = 0;
  std::size_t first_triangle = 0;
  std::size_t end_triangle = 0;
};

/// What became of the depth frames a fusion visited. The same rules for `map`, `run` and
/// `--reintegrate`: a frame is fused unless it has no pose, its images cannot be read, its pose is
/// not finite or none of its depth lies in the TSDF's range.
struct FrameCounts {
  std::size_t visited = 0;          ///< depth.txt entries visited (after `every`, `max_frames`)
  std::size_t fused = 0;            ///< integrated into a TSDF
  std::size_t no_pose = 0;          ///< outside the trajectory's time span or in a gap
  std::size_t unreadable = 0;       ///< a missing or undecodable image, or a wrong-sized depth
  std::size_t non_finite_pose = 0;  ///< the trajectory gave a NaN or infinite pose
  std::size_t no_depth_in_range = 0;
  std::size_t without_color = 0;  ///< fused, but without colour: its colour image has another size
  std::size_t skipped() const { return no_pose + unreadable + non_finite_pose + no_depth_in_range; }
};

struct FusedMap {
  /// Held in memory (submap_folder empty): the sub-maps' meshes one after the other, each
  /// triangle indexing its own sub-map's vertices. Streamed (submap_folder set): empty, and each
  /// sub-map's mesh is a file of its own there (submap_file), read where it is needed
  /// (submap_mesh), so that no stage holds all of a long recording's sub-maps.
  TriangleMesh mesh;
  std::filesystem::path submap_folder;
  std::vector<Submap> submaps;       ///< in time order; one if config.submap_length is 0
  std::vector<double> fused_stamps;  ///< depth stamps of the frames fused, in order
  FrameCounts frames;
  std::size_t active_voxels = 0;  ///< summed over the sub-maps
  std::size_t blocks = 0;         ///< summed over the sub-maps
  /// The largest sub-map's TSDF (at most two are held: one being meshed while the next is fused).
  std::size_t memory_bytes = 0;
  double read_wait_seconds = 0;  ///< waiting for frames (decoding that fusion did not hide)
  double integrate_seconds = 0;
  double mesh_seconds = 0;  ///< fusion stopped for meshing (most of it overlaps fusion)
};

/// The file of sub-map `k` in a folder of streamed sub-maps (FusedMap::submap_folder).
std::filesystem::path submap_file(const std::filesystem::path& folder, std::size_t k);
/// Sub-map `k`'s mesh alone, its triangles indexing its own vertices from 0: read from its file if
/// `fused` streams its sub-maps, else cut out of fused.mesh.
TriangleMesh submap_mesh(const FusedMap& fused, std::size_t k);
/// Every sub-map's mesh one after the other (the vertex and triangle ranges of fused.submaps):
/// fused.mesh, or the streamed sub-maps read and appended. For outputs written whole.
TriangleMesh whole_mesh(const FusedMap& fused);
/// The triangles of all sub-maps, from their ranges (no mesh is read).
std::size_t triangle_count(const FusedMap& fused);

class RidingFusion;

/// The one fusion loop of `map`, `run` and `--reintegrate`. Reads the robot's depth (and colour)
/// frames (config.every, config.max_frames) on a prefetching thread, fuses each at its pose in
/// `poses` (interpolated at its depth stamp) into TSDFs and meshes them with marching cubes. A new
/// sub-map (a fresh TSDF) starts whenever the camera has travelled config.submap_length along
/// `poses` since the current one began; each finished sub-map is meshed and its TSDF freed.
/// A sub-map also starts at the first frame at or after each of `segment_starts` (the odometry
/// starts again there after a tracking failure: the poses before and after are not related).
/// Frames that cannot be used are skipped with a warning and counted (FrameCounts); a robot none
/// of whose frames can be used throws InputError naming its depth.txt. `label` names the run in
/// the progress line ("fusion a (odometry)"). With a `submap_folder`, each sub-map's mesh is
/// written there once meshed (binary PLY, submap_file) and not kept: the FusedMap streams them.
/// The folder is emptied first. With a `rider`, every frame fused is also fused into it.
FusedMap fuse_robot(const RobotRecording& robot, const Trajectory& poses,
                    const FusionConfig& config, const std::string& label,
                    const std::vector<double>& segment_starts = {},
                    const std::filesystem::path& submap_folder = {}, RidingFusion* rider = nullptr);

/// A recording and the poses to fuse it at.
struct PosedRecording {
  const RobotRecording* recording = nullptr;
  const Trajectory* poses = nullptr;
};

/// The same loop over several recordings in turn, all into one TSDF (config.submap_length is
/// ignored) meshed once: one surface per real surface where the recordings' poses agree (the
/// references fused at true or optimised poses). FrameCounts and times are summed; a recording
/// none of whose frames can be used throws as in fuse_robot. Its one Submap spans the stamps of the
/// first and last frame fused, whichever recordings they are of.
FusedMap fuse_recordings(const std::vector<PosedRecording>& recordings, const FusionConfig& config,
                         const std::string& label);

/// A second fusion that rides along with fuse_robot's reading of the frames, so that a reference
/// fused at other poses (the ground truth's) does not read and decode every frame again: each
/// frame fuse_robot fuses is also fused into this one TSDF at the pose `poses` gives at its stamp.
/// Robots are added in turn (start), each before fuse_robot reads it. What it makes is
/// fuse_recordings of the same recordings and poses, bit for bit, if it fused exactly the frames
/// that would, in the same order; complete() tells, and a caller that gets false fuses them again.
class RidingFusion {
 public:
  /// `config` as fuse_recordings would get it (its submap_length is ignored).
  explicit RidingFusion(const FusionConfig& config);
  ~RidingFusion();
  RidingFusion(const RidingFusion&) = delete;
  RidingFusion& operator=(const RidingFusion&) = delete;

  /// The recording fuse_robot reads next, and its poses for this fusion (kept by pointer).
  void start(const RobotRecording& robot, const Trajectory& poses);
  /// Called by fuse_robot with each frame it fused (depth.txt index `frame.index`).
  void fuse(const Frame& frame);
  /// Whether every recording started was fused frame for frame as fuse_recordings would.
  bool complete() const;
  /// The map, meshed once (one Submap); its integrate_seconds are this fusion's own.
  FusedMap finish();

 private:
  struct State;
  std::unique_ptr<State> state_;
};

/// The trajectory's poses at every depth stamp of the robot's depth.txt where it has one.
Trajectory poses_at_depth_stamps(const RobotRecording& robot, const Trajectory& trajectory);

/// The stamps (among `fused_stamps`) chosen as keyframes on the odometry poses there.
std::vector<double> choose_keyframes(const Trajectory& odometry,
                                     const std::vector<double>& fused_stamps,
                                     const deform::KeyframeSelection& selection);

/// A robot's sub-maps moved onto its optimised keyframe poses (seed eq. 11-13): one optimised
/// deformation graph per sub-map, each following the keyframes of its own time span (the nearest
/// one in time if it holds none), so that two copies of a place seen before and after a drifting
/// loop, which sit apart in the odometry frame, each follow the poses that saw them. The graphs
/// are kept rather than the moved mesh: a sub-map is moved where its mesh is needed
/// (deformed_submap), so that a long recording's mesh is not held twice.
struct SubmapDeformation {
  /// Per sub-map of the FusedMap it was made for, its graph (none for an empty sub-map). No graphs
  /// at all: the sub-maps stay as fused.
  std::vector<std::optional<deform::DeformationGraph>> graphs;
  /// Summed over the sub-maps (iterations: the most of any; converged: all did).
  deform::DeformationStats stats;
  double seconds = 0;  ///< build + optimise
};
SubmapDeformation deform_submaps(const FusedMap& fused,
                                 const std::vector<deform::Keyframe>& keyframes,
                                 const PinholeCamera& camera,
                                 const deform::DeformationOptions& options);
/// Sub-map `k`'s mesh (submap_mesh) moved by its graph.
TriangleMesh deformed_submap(const FusedMap& fused, const SubmapDeformation& deformation,
                             std::size_t k);
/// Every sub-map moved: fused.mesh's vertices, triangles and colours in the same order.
TriangleMesh deformed_mesh(const FusedMap& fused, const SubmapDeformation& deformation);

struct DeformedMap {
  TriangleMesh mesh;
  deform::DeformationStats stats;
  double seconds = 0;  ///< build + optimise + deform
};
/// deform_submaps, then deformed_mesh: the robot's whole mesh moved (for a mesh that is written or
/// measured whole).
DeformedMap deform_robot(const FusedMap& fused, const std::vector<deform::Keyframe>& keyframes,
                         const PinholeCamera& camera, const deform::DeformationOptions& options);

}  // namespace mm::pipeline
