#pragma once
// Private to the pipeline: what a rank of a run over several processes sends rank 0 of the robots
// it owns (run_pipeline with an Exchange). Every rank reads the manifest, so a robot's recording
// (its folder, camera and lists' paths) is known everywhere; what only its owner reads, its
// trajectory files and images, travels as these messages. Doubles and floats go byte for byte,
// so rank 0 holds exactly what the owner computed.

#include <filesystem>
#include <string>

#include "multimesh/data/exchange.h"
#include "multimesh/odometry/odometry.h"
#include "multimesh/pipeline/stages.h"

namespace mm::pipeline {

/// A robot's tracking (as the stage cache stores it).
void put_odometry(MessageWriter& message, const odometry::OdometryResult& odometry);
odometry::OdometryResult get_odometry(MessageReader& message, const std::string& robot);

/// Everything of a RobotInput but its recording: the trajectories read or tracked, and the
/// tracking's stats.
void put_robot_input(MessageWriter& message, const RobotInput& robot);
/// Fills `robot`'s fields from the message; its recording stays as it is.
void get_robot_input(MessageReader& message, RobotInput& robot);

/// A fused map whose sub-maps are streamed (FusedMap::submap_folder): its fields and the bytes of
/// every sub-map's file.
void put_fused_map(MessageWriter& message, const FusedMap& map);
/// The map, its sub-maps' files written into `submap_folder` (emptied first) under the names the
/// owner gave them, so that they are the files the owner's fusion wrote, byte for byte.
FusedMap get_fused_map(MessageReader& message, const std::filesystem::path& submap_folder);

/// Stage seconds, to be summed over the ranks.
void put_stage_times(MessageWriter& message, const StageTimes& times);
void add_stage_times(MessageReader& message, StageTimes& times);

}  // namespace mm::pipeline
