#pragma once
// Private to the pipeline: the stages each robot runs on its own data, over the ranks of a run.
// Each rank runs them for its share of the robots (share_of_rank, manifest order) and rank 0 gets
// what it needs of them as messages (robot_messages.h): the odometry, the keyframes, the fusions.
// In a run of one process the one rank owns every robot and nothing is sent.
//
// The stage cache of OUT/stages (`--resume`) is rank 0's: an owner sends rank 0 the key of each
// stage it is about to run, and rank 0 answers with the stage an earlier run stored under that
// key, whichever rank ran it then; rank 0 stores every robot's finished stages as they arrive. So
// a run resumes with any number of ranks. On other ranks `cache` is a scratch folder's, where
// their fusions stream their sub-maps until they are sent.

#include <functional>
#include <optional>
#include <vector>

#include "multimesh/data/exchange.h"
#include "multimesh/loops/detect.h"
#include "multimesh/pipeline/config.h"
#include "multimesh/pipeline/stages.h"
#include "stage_cache.h"

namespace mm::pipeline {

/// Runs `body`, this rank's own work, so that an input error on any rank ends every rank alike
/// (the others would wait for its messages forever): the rank that found it throws its own error,
/// every other rank the lowest failing rank's message.
void on_every_rank(Exchange& ranks, const std::function<void()>& body);

/// Every rank: tracks its robots that have no odometry (or takes the tracking rank 0 has stored),
/// and if `detects` extracts their keyframes and detects the loop closures with the other ranks
/// (loops::detect_loop_closures over the ranks). Rank 0 then holds every robot's inputs and gets
/// the detection (none on the other ranks, or if not `detects`).
std::optional<loops::LoopDetection> run_robot_front_ends(RunInputs& inputs, bool detects,
                                                         const PipelineConfig& config,
                                                         StageCache& cache, StageTimes& times,
                                                         Exchange& ranks);

/// Every rank: its robots' odometry-frame fusions (or those rank 0 has stored), each frame also
/// fused into `rider` if one is given (a run of one process). Rank 0 gets every robot's, in robot
/// order, with the other ranks' stage seconds added to `times`; the other ranks get none.
std::vector<FusedMap> fuse_robots(const RunInputs& inputs, const PipelineConfig& config,
                                  StageCache& cache, StageTimes& times, RidingFusion* rider,
                                  Exchange& ranks);

}  // namespace mm::pipeline
