// Morton (Z-order) codes: the bits of three quantised coordinates interleaved, so that points close in
// space get close codes. Used to order the initial Gaussians (train/spatial_order) and the cull index's
// cells (render/cull_index).
#pragma once
#include <cstdint>

namespace gss {

// The low `bits` bits of x at every third bit position (bit b of x goes to bit 3 b); bits <= 21.
inline uint64_t spread_bits3(uint32_t x, int bits) {
  uint64_t r = 0;
  for (int b = 0; b < bits; ++b) r |= uint64_t((x >> b) & 1u) << (3 * b);
  return r;
}

// The 3 x `bits`-bit code of the cell (qx, qy, qz); x is the lowest of each triple.
inline uint64_t morton_code3(uint32_t qx, uint32_t qy, uint32_t qz, int bits) {
  return spread_bits3(qx, bits) | spread_bits3(qy, bits) << 1 | spread_bits3(qz, bits) << 2;
}

}  // namespace gss
