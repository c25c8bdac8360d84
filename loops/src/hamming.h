#pragma once
// Private to loops/: the Hamming distance of two binary descriptors.

#include <cstdint>
#include <cstring>

#include "multimesh/loops/keyframes.h"

namespace mm::loops {

inline int hamming(const BinaryDescriptor& a, const BinaryDescriptor& b) {
  int bits = 0;
  for (std::size_t k = 0; k < a.size(); k += 8) {
    std::uint64_t x, y;
    std::memcpy(&x, a.data() + k, 8);
    std::memcpy(&y, b.data() + k, 8);
    bits += __builtin_popcountll(x ^ y);
  }
  return bits;
}

}  // namespace mm::loops
