#include "recording_faults.h"

#include <algorithm>
#include <cmath>

#include "multimesh/synth/random.h"

namespace mm::synth {
namespace {

/// Frames kept clear of dropouts at each end: a recording starts and ends tracked.
constexpr std::size_t kClearEnds = 10;
/// The occluder of a too-close dropout covers this share of the image's width and of its
/// height, about nine tenths of the pixels.
constexpr double kOccluderShare = 0.95;
/// Exposure steps come about once in this many frames (a second at 30 Hz).
constexpr double kFramesPerExposureStep = 30.0;

void drop_outs(std::vector<FrameFaults>& out, const RecordingFaults& faults, Rng& rng) {
  const std::size_t frames = out.size();
  if (faults.dropout_places == 0 || frames <= 2 * kClearEnds) return;
  const std::size_t span = frames - 2 * kClearEnds;
  const std::size_t places = faults.dropout_places;
  const std::size_t lo = std::max<std::size_t>(faults.dropout_min_frames, 1);
  const std::size_t hi = std::max(faults.dropout_max_frames, lo);
  for (std::size_t k = 0; k < places; ++k) {
    // Evenly spread, each within a quarter of its share of the span.
    const double share = double(span) / double(places + 1);
    const double centre = kClearEnds + share * double(k + 1) + rng.uniform(-0.25, 0.25) * share;
    const std::size_t length = lo + std::size_t(rng.uniform() * double(hi - lo + 1));
    const std::size_t first = std::size_t(std::max(0.0, centre - 0.5 * double(length)));
    const Dropout kind = k % 2 == 0 ? Dropout::kWholeFrame : Dropout::kTooClose;
    for (std::size_t i = first; i < std::min(first + length, frames - kClearEnds); ++i) {
      out[i].dropout = kind;
    }
  }
}

void exposures(std::vector<FrameFaults>& out, const RecordingFaults& faults, Rng& rng) {
  if (faults.exposure_change <= 0) return;
  double gain = 1.0;
  for (FrameFaults& f : out) {
    if (rng.uniform() < 1.0 / kFramesPerExposureStep) {
      gain = std::exp(rng.normal(faults.exposure_change));
    }
    f.gain = gain;
  }
}

}  // namespace

std::vector<FrameFaults> plan_faults(std::size_t frames, const RecordingFaults& faults,
                                     std::uint64_t seed) {
  std::vector<FrameFaults> out(frames);
  Rng rng(seed);
  drop_outs(out, faults, rng);
  exposures(out, faults, rng);
  return out;
}

void apply_faults(const FrameFaults& f, DepthImage& depth, ColorImage& color) {
  if (f.gain != 1.0) {
    for (std::uint8_t& c : color.data) {
      c = std::uint8_t(std::clamp(std::lround(c * f.gain), 0L, 255L));
    }
  }
  if (f.dropout == Dropout::kWholeFrame) {
    std::fill(depth.data.begin(), depth.data.end(), 0.0f);
  } else if (f.dropout == Dropout::kTooClose) {
    const int u0 = int(std::lround(depth.width * (1 - kOccluderShare) / 2));
    const int v0 = int(std::lround(depth.height * (1 - kOccluderShare) / 2));
    for (int v = v0; v < depth.height - v0; ++v) {
      for (int u = u0; u < depth.width - u0; ++u) {
        depth.at(u, v) = 0.0f;
        if (u < color.width && v < color.height) {
          for (int c = 0; c < 3; ++c) color.at(u, v, c) = 20;
        }
      }
    }
  }
}

}  // namespace mm::synth
