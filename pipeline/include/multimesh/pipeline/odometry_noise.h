#pragma once
// The noise of each robot's odometry edges, measured instead of assumed. PoseGraphNoise's random
// walk (millimetres plus centimetres per square-root metre) is a bound for a poor tracker; a good
// one is ten or a hundred times better between keyframes, and odometry weighed that loosely lets
// the closures' and registrations' own errors bend a trajectory that was right. The sub-map
// registration measures every pair of a robot's consecutive keyframes again, densely and
// independently of the tracker: how far the two measurements differ bounds the odometry's noise.

#include <cstddef>
#include <string>
#include <vector>

#include "multimesh/data/pose_graph.h"
#include "multimesh/pipeline/submap_registration.h"

namespace mm::pipeline {

/// One robot's odometry noise over its assumed one, per axis: sigma measured / sigma assumed.
struct OdometryNoiseScale {
  char robot = 0;          ///< the robot's key character
  std::size_t pairs = 0;   ///< keyframe pairs the scales are measured over
  double translation = 1;  ///< of the translation sigma
  double rotation = 1;     ///< of the rotation sigma
};

/// For each robot with at least 6 of its odometry edges registered again by `constraints` (edges
/// from one keyframe to the next of one robot, as the sub-map registration chains them): the
/// clipped rms (closure_noise.h) of the differences between the two measurements, each component
/// over the sigma that the odometry edge's (diagonal) information assumes for it. The difference
/// holds the registration's error as well as the odometry's, so the scale bounds the odometry's
/// noise from above. Robots with fewer pairs get the scale measured over all robots' pairs
/// together, if those are 6 or more; otherwise none is given. Ordered by key character.
std::vector<OdometryNoiseScale> measure_odometry_noise(
    const PoseGraph& graph, const std::vector<SubmapConstraint>& constraints);

/// Gives each odometry edge of `graph` of a robot in `scales` the information of the same edge
/// of `assumed` (the graph as built: edge e of both is the same measurement) divided by the
/// scales: translation block / t^2, rotation block / r^2, the blocks between / (t r).
void set_odometry_noise(PoseGraph& graph, const PoseGraph& assumed,
                        const std::vector<OdometryNoiseScale>& scales);

}  // namespace mm::pipeline
