#pragma once
// The small synthetic dataset of the pipeline's tests: 2 robots x 60 frames at 160x120, made at
// test time in a few seconds.

#include "multimesh/synth/synthetic_dataset.h"

namespace mm::test {

inline synth::SynthOptions small_synthetic() {
  synth::SynthOptions options;
  options.robots = 2;
  options.frames = 60;
  options.seed = 7;
  // Quarter VGA halved again: 160x120 keeps the test well under a minute in Release.
  options.camera = PinholeCamera{160, 120, 131.25, 131.25, 79.5, 59.5, 5000.0};
  options.keyframe_every = 3;
  options.closures.min_frame_gap = 30;
  options.closures.min_spacing = 4;
  return options;
}

}  // namespace mm::test
