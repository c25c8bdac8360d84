#pragma once
// Portable random numbers for the synthetic data: std::mt19937_64 is specified bit-exactly by the
// standard, but std::uniform_real_distribution and std::normal_distribution are not (libstdc++ and
// libc++ give different sequences), so the distributions here are written out by hand. Same seed,
// same dataset, on any standard library.

#include <cmath>
#include <cstdint>
#include <random>

namespace mm::synth {

class Rng {
 public:
  explicit Rng(std::uint64_t seed) : engine_(seed) {}

  /// Uniform in [0, 1): the top 53 bits of one 64-bit draw.
  double uniform() { return double(engine_() >> 11) * (1.0 / 9007199254740992.0); }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Uniform integer in [0, n) for n > 0 (modulo bias below 2^-40 for the n we use).
  std::uint64_t index(std::uint64_t n) { return engine_() % n; }
  /// Standard normal by Box-Muller (both values are used, so no state is cached: simpler to
  /// reproduce; one normal per two uniforms).
  double normal() {
    const double u1 = 1.0 - uniform();  // (0, 1]: log is finite
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }
  double normal(double sigma) { return sigma * normal(); }

 private:
  std::mt19937_64 engine_;
};

/// A seed for an independent stream (robot, frame, ...) derived from a base seed: splitmix64 of the
/// combination, so that streams do not overlap in practice and each frame's noise can be drawn in
/// any thread in any order.
inline std::uint64_t derive_seed(std::uint64_t seed, std::uint64_t a, std::uint64_t b = 0) {
  std::uint64_t z = seed ^ (a * 0x9E3779B97F4A7C15ull) ^ (b * 0xD1B54A32D192ED03ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

}  // namespace mm::synth
