// One pass of a stable LSD radix sort of (ulong key, uint value) pairs on the digit
// (key >> shift) & (RADIX - 1), RADIX = 1 << RADIX_BITS (host: lib/render/sort.cpp):
//   radix_histogram: per segment, how many keys carry each digit;
//   exclusive_scan of that table, laid out digit-major / segment-minor, gives every (digit, segment)
//   its first output position: all smaller digits first, then the same digit from earlier segments;
//   radix_scatter: each segment moves its keys, in input order, to those positions.
// A segment is a contiguous run of `seg_len` pairs owned by one work-item, which walks it sequentially,
// so equal digits keep their input order (stable) and the result does not depend on scheduling.
#ifndef RADIX_BITS
#define RADIX_BITS 8
#endif
#define RADIX (1u << RADIX_BITS)
#define DIGIT(key, shift) ((uint)((key) >> (shift)) & (RADIX - 1u))

// radix_histogram: one work-item per segment of `seg_len` consecutive pairs.
__kernel void radix_histogram(__global const ulong* keys,  // [n]
                              const uint n,
                              const uint seg_len,
                              const uint n_segments,
                              const uint shift,
                              __global uint* counts) {     // [RADIX, n_segments] digit-major
  const uint seg = get_global_id(0);
  if (seg >= n_segments) return;
  uint hist[RADIX];
  for (uint d = 0; d < RADIX; ++d) hist[d] = 0;
  const uint begin = seg * seg_len;
  const uint end = min(begin + seg_len, n);
  for (uint i = begin; i < end; ++i) ++hist[DIGIT(keys[i], shift)];
  for (uint d = 0; d < RADIX; ++d) counts[d * n_segments + seg] = hist[d];
}

// radix_scatter: one work-item per segment; writes each pair to the next free slot of its digit.
__kernel void radix_scatter(__global const ulong* keys_in,   // [n]
                            __global const uint* values_in,  // [n]
                            const uint n,
                            const uint seg_len,
                            const uint n_segments,
                            const uint shift,
                            __global const uint* starts,     // [RADIX * n_segments + 1] scanned counts
                            __global ulong* keys_out,        // [n]
                            __global uint* values_out) {     // [n]
  const uint seg = get_global_id(0);
  if (seg >= n_segments) return;
  uint next[RADIX];
  for (uint d = 0; d < RADIX; ++d) next[d] = starts[d * n_segments + seg];
  const uint begin = seg * seg_len;
  const uint end = min(begin + seg_len, n);
  for (uint i = begin; i < end; ++i) {
    const ulong key = keys_in[i];
    const uint pos = next[DIGIT(key, shift)]++;
    keys_out[pos] = key;
    values_out[pos] = values_in[i];
  }
}
