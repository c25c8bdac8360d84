// Stage "evaluation" (stages.h): trajectories and maps against the ground truth.

#include <cmath>
#include <map>

#include "multimesh/data/progress.h"
#include "multimesh/pipeline/stages.h"

namespace mm::pipeline {

std::vector<bool> judge_closures_by_truth(const RunInputs& inputs) {
  // The bounds the loop detector is held to (docs/loops.md): a closure this close to the truth
  // is a place recognised and registered, farther is a wrong one.
  constexpr double kMaxTranslation = 0.05, kMaxRotationDeg = 3.0;
  std::map<std::string, const Trajectory*> truth;
  for (const RobotInput& r : inputs.robots) truth[r.recording.id] = &*r.truth;
  std::vector<bool> correct;
  for (const NumberedClosure& c : inputs.closures) {
    const LoopClosure& lc = c.closure;
    const auto ti = truth.count(lc.robot_i) ? truth[lc.robot_i]->at(lc.stamp_i) : std::nullopt;
    const auto tj = truth.count(lc.robot_j) ? truth[lc.robot_j]->at(lc.stamp_j) : std::nullopt;
    if (!ti || !tj) {  // not verifiable: not counted as correct
      correct.push_back(false);
      continue;
    }
    const Pose error = (ti->inverse() * *tj).inverse() * lc.T_ci_cj;
    const double angle_deg = Eigen::AngleAxisd(error.linear()).angle() * 180.0 / M_PI;
    correct.push_back(error.translation().norm() <= kMaxTranslation &&
                      angle_deg <= kMaxRotationDeg);
  }
  return correct;
}

TrajectoryEvaluation evaluate_trajectories(const RunInputs& inputs,
                                           const std::vector<RobotCorrection>& corrections,
                                           const std::vector<std::vector<std::size_t>>& groups) {
  TrajectoryEvaluation e;
  std::vector<MatchedPositions> after_per_robot;
  double sum_sq_before = 0;
  std::size_t pairs_before = 0;
  for (std::size_t r = 0; r < inputs.robots.size(); ++r) {
    const RobotInput& robot = inputs.robots[r];
    // Before: each robot's odometry on its own; its frame is arbitrary, so it is aligned alone.
    const MatchedPositions before = match_positions(robot.frames_odometry, *robot.truth);
    const AteFigures ate_before = ate(before, align_rigid(before));
    sum_sq_before += ate_before.rmse * ate_before.rmse * double(ate_before.pairs);
    pairs_before += ate_before.pairs;
    e.before_per_robot[robot.recording.id] = ate_before;
    after_per_robot.push_back(match_positions(corrections[r].frames_corrected, *robot.truth));
    // After, alone: a robot in no group is in a frame of its own (overwritten below otherwise).
    e.after_per_robot[robot.recording.id] =
        ate(after_per_robot.back(), align_rigid(after_per_robot.back()));
  }
  // After: the robots of a group in one frame, so one alignment for all of them.
  for (std::size_t g = 0; g < groups.size(); ++g) {
    MatchedPositions together;
    for (std::size_t r : groups[g]) together.append(after_per_robot[r]);
    const Pose alignment = align_rigid(together);
    for (std::size_t r : groups[g]) {
      e.after_per_robot[inputs.robots[r].recording.id] = ate(after_per_robot[r], alignment);
    }
    if (g == 0) {
      e.joint_alignment = alignment;
      e.ate_after = ate(together, alignment);
    }
  }
  e.ate_before_rmse = pairs_before ? std::sqrt(sum_sq_before / double(pairs_before)) : 0;
  return e;
}

namespace {

/// Each robot's odometry-frame mesh placed by its first true pose: the map before correction, in
/// the truth's frame, one robot after the other; `part_ends` gets where each one's triangles end.
TriangleMesh placed_by_first_true_pose(const RunInputs& inputs,
                                       const std::vector<const TriangleMesh*>& meshes,
                                       std::vector<std::size_t>& part_ends) {
  std::vector<TriangleMesh> placed;
  for (std::size_t r = 0; r < inputs.robots.size(); ++r) {
    const RobotInput& robot = inputs.robots[r];
    for (const StampedPose& p : robot.frames_odometry.poses()) {
      if (const auto truth = robot.truth->at(p.timestamp)) {
        placed.push_back(transformed(*meshes[r], *truth * p.pose.inverse()));
        part_ends.push_back((part_ends.empty() ? 0 : part_ends.back()) +
                            placed.back().num_triangles());
        break;
      }
    }
  }
  return merge_meshes(std::move(placed));
}

}  // namespace

MeshEvaluation evaluate_meshes(const RunInputs& inputs, const TriangleMesh& reference_mesh,
                               const MapsToEvaluate& maps, const Pose& joint_alignment,
                               const EvaluationConfig& config) {
  const ReferenceSurface reference(reference_mesh, config.sample_spacing, config.samples);
  const double threshold = config.completeness_threshold;
  MeshEvaluation e;
  Progress progress("evaluation: mesh metrics", 4, "maps");
  std::vector<std::size_t> part_ends;
  const TriangleMesh before = placed_by_first_true_pose(inputs, maps.odometry_meshes, part_ends);
  e.before = reference.figures(before, threshold, part_ends);
  progress.advance();
  e.after = reference.figures(transformed(*maps.merged, joint_alignment), threshold);
  progress.advance();
  if (maps.truth_fusion) e.truth_fusion = reference.figures(*maps.truth_fusion, threshold);
  progress.advance();
  if (maps.reintegrated) {
    e.reintegrated = reference.figures(transformed(*maps.reintegrated, joint_alignment), threshold);
  }
  progress.advance();
  progress.finish();
  return e;
}

}  // namespace mm::pipeline
