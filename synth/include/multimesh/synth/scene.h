#pragma once
// A procedural indoor scene for the synthetic dataset: a room of a few metres (floor and four
// walls, open at the top so overview pictures look in), tables, cabinets, boxes and pillars. Every
// surface is cut into small flat-coloured cells with random brightness and coloured posters, so
// that images have corners and edges for feature matching. World frame: z up, floor at z = 0.

#include <cstdint>
#include <string>

#include "multimesh/data/mesh.h"

namespace mm::synth {

/// Which scene: the furnished room, or one of the two made to test fusion away from the room's
/// distances (bench/, scripts/bench_fusion.sh).
enum class SceneKind {
  kRoom,  ///< the furnished room (make_indoor_scene): surfaces 0.5-6 m from the cameras
  /// A hall of 15 x 13 m seen from its middle, 3-8 m from the cameras: poles 6 cm thick, railings
  /// of 3-4 cm bars, chairs and tables on legs of 3 cm, i.e. structures a few pixels wide.
  kFarHall,
  /// A table top 1.2 x 0.9 m with small objects (boxes, cans, a book, a pencil), 0.3-1 m from
  /// the cameras circling above it.
  kCloseTable,
};

struct SceneOptions {
  SceneKind kind = SceneKind::kRoom;
  /// The room's size (kRoom only; the other scenes have fixed sizes).
  double length_m = 7.0;  ///< room extent along x
  double width_m = 5.5;   ///< along y
  double wall_height_m = 2.5;
  double cell_m = 0.06;  ///< texture cell size (and tessellation)
  /// Turns of the room's loop each robot walks over its frames (kRoom only). 1.05 ends a little
  /// past the start, so that the end sees again what the start saw. The pace is the path over the
  /// frames: 300 frames a turn is the default's; a long recording of a robot going round and round
  /// keeps that pace with laps = 1.05 * frames / 300 (its path, sub-maps and drift then grow with
  /// its length, as a real long recording's do, where more frames of one turn would only slow it).
  double laps = 1.05;
};

/// Deterministic for a seed: the seed jitters furniture by a few centimetres and picks colours.
/// Triangles wind counter-clockwise seen from the side the robots see (TriangleMesh's convention).
TriangleMesh make_indoor_scene(const SceneOptions& options, std::uint64_t seed);

/// The scene of `options.kind`, deterministic for a seed, wound as make_indoor_scene's.
TriangleMesh make_scene(const SceneOptions& options, std::uint64_t seed);

/// Name of a scene kind on the command line ("room", "far", "close") and back; parse throws
/// InputError for another name.
const char* scene_kind_name(SceneKind kind);
SceneKind parse_scene_kind(const std::string& name);

/// Axis-aligned box [lo, hi] seen from outside, cells of about `cell_m` with colour `base` varied
/// per cell. Exposed for tests and benchmarks that need an analytic shape.
void add_box(TriangleMesh& mesh, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi,
             const Eigen::Vector3d& base_rgb, double cell_m, std::uint64_t seed);

}  // namespace mm::synth
