// The per-robot stages over the ranks (robot_ranks.h): each rank's own robots, the stage cache
// asked on rank 0, and what rank 0 gathers.

#include "robot_ranks.h"

#include <cassert>
#include <exception>
#include <functional>
#include <map>
#include <optional>

#include "multimesh/data/error.h"
#include "robot_messages.h"
#include "stage_timing.h"

namespace mm::pipeline {

namespace {

/// Robot index (in inputs.robots) -> a text about it: a stage's key, or rank 0's answer.
using PerRobot = std::map<std::size_t, std::string>;
using Answer = std::function<std::string(std::size_t robot, const std::string& key)>;

RankShare my_robots(const RunInputs& inputs, const Exchange& ranks) {
  return share_of_rank(inputs.robots.size(), ranks.rank(), ranks.size());
}

/// Every rank sends rank 0 the keys of its robots' stages; rank 0 answers each with
/// `answer(robot, key)` (which runs on rank 0 alone), in robot order; every rank gets the answers
/// to its own keys.
PerRobot ask_rank0(Exchange& ranks, const PerRobot& keys, const Answer& answer) {
  PerRobot answers;
  if (ranks.size() == 1) {
    for (const auto& [robot, key] : keys) answers[robot] = answer(robot, key);
    return answers;
  }
  MessageWriter asking;
  for (const auto& [robot, key] : keys) {
    asking.put<std::uint64_t>(robot);
    asking.put_string(key);
  }
  std::vector<std::string> to_rank(ranks.size());
  to_rank[0] = asking.take();
  const std::vector<std::string> asked = ranks.all_to_all(to_rank);
  std::vector<std::string> replies(ranks.size());
  for (int k = 0; ranks.rank() == 0 && k < ranks.size(); ++k) {
    MessageReader question(asked[k]);
    MessageWriter reply;
    while (!question.at_end()) {
      const auto robot = question.get<std::uint64_t>();
      const std::string key = question.get_string();
      reply.put<std::uint64_t>(robot);
      reply.put_string(answer(robot, key));
    }
    replies[k] = reply.take();
  }
  const std::vector<std::string> answered = ranks.all_to_all(replies);
  MessageReader reply(answered[0]);
  while (!reply.at_end()) {
    const auto robot = reply.get<std::uint64_t>();
    answers[robot] = reply.get_string();
  }
  return answers;
}

/// The robots of this rank that have no odometry, tracked from their images or taken from the
/// tracking rank 0 has stored under the same key. Returns the keys of those tracked here, for
/// rank 0 to store.
PerRobot track_robots(RunInputs& inputs, const PipelineConfig& config, StageCache& cache,
                      StageTimes& times, Exchange& ranks) {
  const RankShare mine = my_robots(inputs, ranks);
  PerRobot keys;
  on_every_rank(ranks, [&] {
    for (std::size_t r = mine.begin; r < mine.end; ++r) {
      const RobotInput& robot = inputs.robots[r];
      if (!needs_tracking(robot)) continue;
      keys[r] = cache.odometry_key(robot.recording, config,
                                   robot.prior_odometry ? &*robot.prior_odometry : nullptr);
    }
  });
  const PerRobot stored = ask_rank0(ranks, keys, [&](std::size_t r, const std::string& key) {
    const std::optional<odometry::OdometryResult> found =
        cache.load_odometry(inputs.robots[r].recording.id, key);
    if (!found) return std::string();
    MessageWriter message;
    put_odometry(message, *found);
    return message.take();
  });
  PerRobot tracked_here;
  on_every_rank(ranks, [&] {
    for (const auto& [r, key] : keys) {
      RobotInput& robot = inputs.robots[r];
      odometry::OdometryResult tracked;
      if (const std::string& message = stored.at(r); !message.empty()) {
        MessageReader reader(message);
        tracked = get_odometry(reader, robot.recording.id);
      } else {
        tracked = timed(times, "odometry", [&] { return track_robot(robot, config.frontend); });
        // Only rank 0's cache is ever read: another rank's tracking is stored there on arrival.
        if (ranks.rank() == 0 && !tracked.trajectory.empty())
          cache.store_odometry(robot.recording.id, key, tracked);
        tracked_here[r] = key;
      }
      use_tracked_odometry(robot, std::move(tracked));
    }
  });
  return tracked_here;
}

/// Rank 0 gets what every other rank made of its own robots: their inputs as read or tracked
/// (and stores the tracking done there).
void gather_robot_inputs(RunInputs& inputs, const PerRobot& tracked_here, StageCache& cache,
                         Exchange& ranks) {
  if (ranks.size() == 1) return;
  const RankShare mine = my_robots(inputs, ranks);
  std::vector<std::string> to_rank(ranks.size());
  if (ranks.rank() != 0) {
    MessageWriter message;
    for (std::size_t r = mine.begin; r < mine.end; ++r) {
      put_robot_input(message, inputs.robots[r]);
      const auto tracked = tracked_here.find(r);
      message.put_string(tracked == tracked_here.end() ? "" : tracked->second);
    }
    to_rank[0] = message.take();
  }
  const std::vector<std::string> received = ranks.all_to_all(to_rank);
  if (ranks.rank() != 0) return;
  for (int k = 1; k < ranks.size(); ++k) {
    MessageReader message(received[k]);
    const RankShare theirs = share_of_rank(inputs.robots.size(), k, ranks.size());
    for (std::size_t r = theirs.begin; r < theirs.end; ++r) {
      RobotInput& robot = inputs.robots[r];
      get_robot_input(message, robot);
      if (const std::string key = message.get_string(); !key.empty()) {
        cache.store_odometry(robot.recording.id, key, {robot.odometry, *robot.tracking});
      }
    }
    assert(message.at_end());
  }
}

/// The closures detected over the ranks: each rank extracts its robots' keyframes, and loop
/// detection passes between the ranks only what it needs (loops::detect_loop_closures).
loops::LoopDetection detect_over_ranks(const RunInputs& inputs, const PipelineConfig& config,
                                       StageTimes& times, Exchange& ranks) {
  const RankShare mine = my_robots(inputs, ranks);
  std::vector<loops::RobotKeyframes> keyframes(inputs.robots.size());
  on_every_rank(ranks, [&] {
    for (std::size_t r = 0; r < inputs.robots.size(); ++r) {
      if (mine.holds(r)) {
        keyframes[r] = timed(times, "loop_detection",
                             [&] { return robot_keyframes(inputs.robots[r], config.frontend); });
      }
      keyframes[r].robot_id = inputs.robots[r].recording.id;
    }
  });
  return timed(times, "loop_detection", [&] {
    return loops::detect_loop_closures(keyframes, config.frontend.detection, ranks);
  });
}

/// Rank 0 gets the fusions the other ranks made (writing their sub-maps where its own fusion
/// would have streamed them, and storing them) and their stage seconds. One robot at a time, so
/// that neither end holds more than one robot's sub-maps in a message. `fused` holds this rank's
/// fusions, and on rank 0 those it had stored too.
std::vector<FusedMap> gather_fused_maps(const RunInputs& inputs,
                                        std::vector<std::optional<FusedMap>> fused,
                                        const PerRobot& fused_here, StageCache& cache,
                                        StageTimes& times, Exchange& ranks) {
  const std::size_t robots = inputs.robots.size();
  for (std::size_t r = 0; ranks.size() > 1 && r < robots; ++r) {
    const int owner = owner_of_item(r, robots, ranks.size());
    if (owner == 0) continue;
    std::vector<std::string> to_rank(ranks.size());
    if (ranks.rank() == owner) {
      MessageWriter message;
      const auto here = fused_here.find(r);
      message.put<std::uint8_t>(here != fused_here.end());
      if (here != fused_here.end()) {  // else rank 0 had it stored
        message.put_string(here->second);
        put_fused_map(message, *fused[r]);
      }
      to_rank[0] = message.take();
      fused[r].reset();  // its sub-maps' files go with the scratch folder
    }
    const std::vector<std::string> received = ranks.all_to_all(to_rank);
    if (ranks.rank() != 0) continue;
    MessageReader message(received[owner]);
    if (message.get<std::uint8_t>() == 0) continue;
    const std::string& id = inputs.robots[r].recording.id;
    const std::string key = message.get_string();
    fused[r] = get_fused_map(message, cache.submap_folder(id, "fusion"));
    cache.store_fused_map(id, "fusion", key, *fused[r]);
    assert(message.at_end());
  }
  if (ranks.size() > 1) {
    MessageWriter message;
    if (ranks.rank() != 0) put_stage_times(message, times);
    std::vector<std::string> to_rank(ranks.size());
    to_rank[0] = message.take();
    const std::vector<std::string> received = ranks.all_to_all(to_rank);
    if (ranks.rank() != 0) return {};
    for (int k = 1; k < ranks.size(); ++k) {
      MessageReader reader(received[k]);
      add_stage_times(reader, times);
    }
  }
  std::vector<FusedMap> all;
  for (std::optional<FusedMap>& f : fused) {
    assert(f);
    all.push_back(std::move(*f));
  }
  return all;
}

}  // namespace

void on_every_rank(Exchange& ranks, const std::function<void()>& body) {
  std::exception_ptr failure;
  std::string error;
  try {
    body();
  } catch (const InputError& e) {
    failure = std::current_exception();
    error = e.what();
  }
  const std::string first = ranks.size() > 1 ? ranks.first_error(error) : error;
  if (failure && first == error) std::rethrow_exception(failure);
  if (!first.empty()) throw InputError(first);
}

std::optional<loops::LoopDetection> run_robot_front_ends(RunInputs& inputs, bool detects,
                                                         const PipelineConfig& config,
                                                         StageCache& cache, StageTimes& times,
                                                         Exchange& ranks) {
  ranks.set_stage("front_end");
  const PerRobot tracked_here = track_robots(inputs, config, cache, times, ranks);
  std::optional<loops::LoopDetection> detection;
  if (detects) detection = detect_over_ranks(inputs, config, times, ranks);
  ranks.set_stage("front_end");
  gather_robot_inputs(inputs, tracked_here, cache, ranks);
  if (ranks.rank() != 0) return std::nullopt;
  return detection;
}

std::vector<FusedMap> fuse_robots(const RunInputs& inputs, const PipelineConfig& config,
                                  StageCache& cache, StageTimes& times, RidingFusion* rider,
                                  Exchange& ranks) {
  ranks.set_stage("fusion");
  const RankShare mine = my_robots(inputs, ranks);
  PerRobot keys;
  on_every_rank(ranks, [&] {
    for (std::size_t r = mine.begin; r < mine.end; ++r) {
      const RobotInput& robot = inputs.robots[r];
      keys[r] =
          cache.fusion_key(robot.recording, "fusion", robot.odometry, robot.segment_starts, config);
    }
  });
  std::vector<std::optional<FusedMap>> fused(inputs.robots.size());
  const PerRobot stored = ask_rank0(ranks, keys, [&](std::size_t r, const std::string& key) {
    fused[r] = cache.load_fused_map(inputs.robots[r].recording.id, "fusion", key);
    return fused[r] ? std::string("stored") : std::string();
  });
  PerRobot fused_here;
  on_every_rank(ranks, [&] {
    for (const auto& [r, key] : keys) {
      const RobotInput& robot = inputs.robots[r];
      // A rider that misses a robot's frames knows it (RidingFusion::complete).
      if (rider) rider->start(robot.recording, *robot.truth);
      if (!stored.at(r).empty()) continue;
      const std::string& id = robot.recording.id;
      fused[r] = fuse_odometry_map(robot, config, cache.submap_folder(id, "fusion"), rider);
      times.add("fusion", fused[r]->integrate_seconds + fused[r]->read_wait_seconds);
      times.add("meshing", fused[r]->mesh_seconds);
      // Only rank 0's cache is ever read (its description hashes every sub-map's file): another
      // rank's fusion is stored there on arrival.
      if (ranks.rank() == 0) cache.store_fused_map(id, "fusion", key, *fused[r]);
      fused_here[r] = key;
    }
  });
  return gather_fused_maps(inputs, std::move(fused), fused_here, cache, times, ranks);
}

}  // namespace mm::pipeline
