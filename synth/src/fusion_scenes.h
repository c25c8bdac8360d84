#pragma once
// The two scenes made to test fusion beyond the room's distances (SceneKind::kFarHall and
// kCloseTable) and the camera paths that see them.

#include <cstddef>
#include <cstdint>

#include "multimesh/data/mesh.h"
#include "multimesh/data/trajectory.h"

namespace mm::synth {

TriangleMesh make_far_hall_scene(std::uint64_t seed);
TriangleMesh make_close_table_scene(std::uint64_t seed);

/// A loop of 1 m radius in the middle of the hall at 1.5 m height, looking outwards with a
/// swaying heading: every structure is 3-8 m away. Robots start at different angles.
Trajectory far_hall_trajectory(int robot, int robots, std::size_t frames, double frame_rate,
                               double first_stamp);
/// A loop of 0.45 m radius 0.5 m above the table top, looking down at a point that wanders
/// around the table's middle: the objects are 0.3-1 m away.
Trajectory close_table_trajectory(int robot, int robots, std::size_t frames, double frame_rate,
                                  double first_stamp);

}  // namespace mm::synth
