#pragma once
// Private to the pipeline: the files a run writes into OUT (each whole or not at all).

#include <filesystem>
#include <vector>

#include "multimesh/data/mesh.h"
#include "multimesh/pipeline/config.h"
#include "multimesh/pipeline/stages.h"

namespace mm::pipeline {

/// Throws OutputError naming the folder if it cannot be made.
void create_folder(const std::filesystem::path& dir);
/// `dir` made empty (what it held removed, or made). Throws OutputError naming it.
void make_empty_folder(const std::filesystem::path& dir);

/// `stem`.ply and/or `stem`.obj, as the config asks.
void write_mesh_formats(const std::filesystem::path& stem, const TriangleMesh& mesh,
                        const OutputConfig& config);

/// `stem`.ply, or `stem`.obj when PLY is off: a robot's mesh in one format.
void write_robot_mesh(const std::filesystem::path& stem, const TriangleMesh& mesh,
                      const OutputConfig& config);

/// What the front end made: odometry/<id>.txt (TUM, the robot's own frame) and
/// odometry/odometry_stats.json for tracked robots; loop_closures_detected.txt (dataset format)
/// and loop_closures_detected_info.txt (each closure's information, docs/loops.md) if closures
/// were detected.
void write_front_end_outputs(const std::filesystem::path& out, const RunInputs& inputs);

/// trajectories/<id>.txt (world frame, TUM), pose_graph.g2o and loop_closures_inliers.txt.
void write_back_end_outputs(const std::filesystem::path& out, const RunInputs& inputs,
                            const BackEndResult& back_end,
                            const std::vector<RobotCorrection>& corrections);

}  // namespace mm::pipeline
