#pragma once
// Private to the pipeline: a stage's body run and its wall time added to the run's StageTimes.

#include <spdlog/spdlog.h>

#include <string>
#include <type_traits>

#include "multimesh/data/stopwatch.h"
#include "multimesh/pipeline/stages.h"

namespace mm::pipeline {

template <typename F>
auto timed(StageTimes& times, const std::string& stage, F&& body) {
  spdlog::info("stage {}", stage);
  const Stopwatch watch;
  if constexpr (std::is_void_v<decltype(body())>) {
    body();
    times.add(stage, watch.seconds());
  } else {
    auto result = body();
    times.add(stage, watch.seconds());
    return result;
  }
}

}  // namespace mm::pipeline
