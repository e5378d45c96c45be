// Hamming distance of two 256-bit binary descriptors (ORB, LBD): 4 popcounts.
#pragma once

#include <cstdint>
#include <cstring>

namespace mgslam {

inline int hamming256(const uint8_t* a, const uint8_t* b) {
  uint64_t x[4], y[4];
  std::memcpy(x, a, 32);
  std::memcpy(y, b, 32);
  return __builtin_popcountll(x[0] ^ y[0]) + __builtin_popcountll(x[1] ^ y[1]) +
         __builtin_popcountll(x[2] ^ y[2]) + __builtin_popcountll(x[3] ^ y[3]);
}

}  // namespace mgslam
