#pragma once
// SplitMix64 (Steele, Lea, Flood 2014): a fast, well-mixed 64-bit hash of a counter, for samples
// that must not depend on the order or thread they are drawn in.

#include <cstdint>

namespace mm {

inline std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

}  // namespace mm
