#pragma once
// The noise of each robot's odometry edges, measured instead of assumed. PoseGraphNoise's random
// walk (millimetres plus centimetres per square-root metre) is a bound for a poor tracker; a good
// one is ten or a hundred times better between keyframes, and odometry weighed that loosely lets
// the closures' and registrations' own errors bend a trajectory that was right. The sub-map
// registration measures every pair of a robot's consecutive keyframes again, densely and
// independently of the tracker: how far the two measurements differ bounds the odometry's noise.

#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include "multimesh/data/pose_graph.h"
#include "multimesh/pipeline/submap_registration.h"

namespace mm::pipeline {

/// One robot's odometry as the registrations measure it: its length scale, and its noise over
/// the assumed one, per axis (sigma measured / sigma assumed).
struct OdometryNoiseScale {
  char robot = 0;          ///< the robot's key character
  std::size_t pairs = 0;   ///< keyframe pairs the scales are measured over
  double translation = 1;  ///< of the translation sigma
  double rotation = 1;     ///< of the rotation sigma
  /// Registered length over odometry length: wheel or visual-inertial odometry is often a per
  /// cent or so long or short, and the depth is metric. The odometry's translations are
  /// multiplied by it.
  double length = 1;
  /// The robot's odometry edges (from, to) that a registration spanning them agrees with at these
  /// scales: the two measurements' whitened difference within the 0.99 quantile of chi-square with
  /// 6 degrees of freedom. Only these are given the measured noise. A tracker's steps beside an
  /// occluder or across a bridged break can be centimetres off with nothing in the bulk's noise
  /// to say so, and a registration that disagrees with them, or none at all, leaves them the
  /// assumed bound.
  std::vector<std::pair<Key, Key>> confirmed;
};

/// For each robot with at least 6 keyframe pairs registered again by `constraints` (pairs of one
/// robot's keyframes, consecutive or further apart): the length scale that fits the odometry's
/// translations between them to the registrations' best, and then the clipped rms
/// (closure_noise.h) of the differences between the two measurements, whitened by the
/// covariance that the odometry edges' information assumes between the two keyframes. The
/// difference holds the registration's error as well as the odometry's, so the scale bounds the
/// odometry's noise from above. Robots with fewer pairs get the scale measured over all robots'
/// pairs together, if those are 6 or more; otherwise none is given. Ordered by key character.
std::vector<OdometryNoiseScale> measure_odometry_noise(
    const PoseGraph& graph, const std::vector<SubmapConstraint>& constraints);

/// Gives each odometry edge of `graph` of a robot in `scales` the measurement of the same edge of
/// `assumed` (the graph as built: edge e of both is the same measurement) with its translation
/// times the length scale, and, if the edge is among the robot's `confirmed`, its information
/// divided by the noise scales: translation block / t^2, rotation block / r^2, the blocks between
/// / (t r). The others keep the assumed information.
void set_odometry_noise(PoseGraph& graph, const PoseGraph& assumed,
                        const std::vector<OdometryNoiseScale>& scales);

}  // namespace mm::pipeline
