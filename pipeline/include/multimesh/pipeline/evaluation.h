#pragma once
// Figures against ground truth: absolute trajectory error (ATE) after a rigid alignment, and mesh
// accuracy and completeness against a reference surface.

#include <cstddef>
#include <cstdint>
#include <memory>
#include <vector>

#include "multimesh/data/mesh.h"
#include "multimesh/data/pose.h"
#include "multimesh/data/trajectory.h"
#include "multimesh/pgo/trajectory_metrics.h"

namespace mm::pipeline {

/// Camera positions of an estimate and of the ground truth at the same stamps.
struct MatchedPositions {
  std::vector<Eigen::Vector3d> estimate;
  std::vector<Eigen::Vector3d> truth;
  void append(const MatchedPositions& other);
};

/// Positions at every stamp of `estimate` where `truth` has a pose: pgo::pair_with_ground_truth,
/// the pairing `multimesh eval-traj` uses, so that the report and eval-traj agree on the same
/// files.
MatchedPositions match_positions(const Trajectory& estimate, const Trajectory& truth);

/// The rigid motion (no scale) that best maps the estimate onto the truth in least squares:
/// pgo::align_rigid (Umeyama). Identity for fewer than 3 pairs.
Pose align_rigid(const MatchedPositions& positions);

using AteFigures = pgo::PositionErrors;
/// Errors of the positions after `T_truth_estimate` (pgo::position_errors).
AteFigures ate(const MatchedPositions& positions, const Pose& T_truth_estimate);

struct MeshFigures {
  double accuracy_mean_m = 0;  ///< mean distance from the map to the reference surface
  double accuracy_median_m = 0;
  double completeness = 0;  ///< fraction of the reference within the threshold of the map
  std::size_t map_triangles = 0;
};

/// The ground-truth surface prepared once for the figures of several maps: a bounding-volume
/// hierarchy over its triangles (accuracy: the exact distance from each sample of a map to it) and
/// its samples (completeness: whether each lies within the threshold of the map). Samples are
/// meshing::sample_surface's at the given spacing (seed 1), thinned evenly to at most
/// `max_samples` on the reference and on each map.
class ReferenceSurface {
 public:
  /// Keeps a reference to `reference`: it must outlive this object.
  ReferenceSurface(const TriangleMesh& reference, double sample_spacing,
                   std::size_t max_samples = 200'000);
  ~ReferenceSurface();
  ReferenceSurface(const ReferenceSurface&) = delete;
  ReferenceSurface& operator=(const ReferenceSurface&) = delete;

  /// With `part_ends` (ascending triangle indices, the last one map.num_triangles()), the map is
  /// a concatenation of parts (each robot's map before correction): the figures are the same, but
  /// completeness searches a hierarchy per part, the distance to the map being the least of those
  /// to its parts (one hierarchy over seed 7's 5.9 M triangles took 1.6 s to build; one over each
  /// robot's 2 M, 0.3 s).
  MeshFigures figures(const TriangleMesh& map, double completeness_threshold,
                      const std::vector<std::size_t>& part_ends = {}) const;
  std::size_t samples() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// ReferenceSurface(reference, sample_spacing).figures(map, threshold), for a single map.
MeshFigures mesh_figures(const TriangleMesh& map, const TriangleMesh& reference, double threshold,
                         double sample_spacing);

/// `mesh` with every vertex (and normal) moved by `T` (in place for a mesh moved in).
TriangleMesh transformed(TriangleMesh mesh, const Pose& T);

}  // namespace mm::pipeline
