#pragma once
// SynthOptions::faults frame by frame: which frames of a robot lose their depth (whole, or to an
// occluder closer than the sensor's range) and the colour gain of each frame.

#include <cstdint>
#include <vector>

#include "multimesh/data/image.h"
#include "multimesh/synth/synthetic_dataset.h"

namespace mm::synth {

enum class Dropout { kNone, kWholeFrame, kTooClose };

struct FrameFaults {
  Dropout dropout = Dropout::kNone;
  double gain = 1.0;  ///< colour exposure, a factor on the nominal
};

/// The faults of each of a robot's `frames` frames. Deterministic for `seed`.
std::vector<FrameFaults> plan_faults(std::size_t frames, const RecordingFaults& faults,
                                     std::uint64_t seed);

/// The frame's depth and colour as the faults leave them.
void apply_faults(const FrameFaults& f, DepthImage& depth, ColorImage& color);

}  // namespace mm::synth
