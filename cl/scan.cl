// Exclusive prefix sum of uint values, in three steps (host: lib/render/scan.cpp):
//   scan_block_sums: the total of each block;
//   (the block totals are scanned by the same two kernels, recursively, until one block is left);
//   scan_block_apply: each block's local exclusive scan plus the scanned total of the blocks before it.
// A block is local_size * per_item consecutive elements; work-item `lid` owns the contiguous run
// [lid * per_item, (lid + 1) * per_item) of its block, so the sequential part walks memory in order and
// the result is bit-for-bit the same on any device (integer adds, fixed partition).

// In-place inclusive scan of one uint per work-item (Hillis-Steele over local memory; any group size).
// Returns this work-item's inclusive prefix; `scratch` holds local_size values.
uint group_inclusive_scan(uint value, __local uint* scratch) {
  const uint lid = get_local_id(0);
  const uint size = get_local_size(0);
  scratch[lid] = value;
  barrier(CLK_LOCAL_MEM_FENCE);
  for (uint stride = 1; stride < size; stride <<= 1) {
    const uint add = lid >= stride ? scratch[lid - stride] : 0u;
    barrier(CLK_LOCAL_MEM_FENCE);  // everyone has read before anyone writes
    scratch[lid] += add;
    barrier(CLK_LOCAL_MEM_FENCE);
  }
  return scratch[lid];
}

// scan_block_sums: one work-group per block, one work-item per run of `per_item` elements.
// Blocks cover [0, n] (index n included), so the group count is n / block + 1.
__kernel void scan_block_sums(__global const uint* in,    // [n]
                              const uint n,
                              const uint per_item,
                              __global uint* block_sums,  // [n_blocks] total of each block
                              __local uint* scratch) {    // [local_size]
  const uint lid = get_local_id(0);
  const uint block = get_local_size(0) * per_item;
  const uint begin = get_group_id(0) * block + lid * per_item;
  const uint end = min(begin + per_item, n);
  uint sum = 0;
  for (uint i = begin; i < end; ++i) sum += in[i];
  const uint total = group_inclusive_scan(sum, scratch);
  if (lid == get_local_size(0) - 1) block_sums[get_group_id(0)] = total;
}

// scan_block_apply: one work-group per block, one work-item per run of `per_item` elements; writes
// out[i] for i in [0, n] (out[n] = total). block_offsets is the exclusive scan of block_sums, or
// unused (has_offsets = 0) when there is a single block.
__kernel void scan_block_apply(__global const uint* in,             // [n]
                               const uint n,
                               const uint per_item,
                               __global const uint* block_offsets,  // [n_blocks + 1] (or unused)
                               const uint has_offsets,
                               __global uint* out,                  // [n + 1]
                               __local uint* scratch) {             // [local_size]
  const uint lid = get_local_id(0);
  const uint block = get_local_size(0) * per_item;
  const uint begin = get_group_id(0) * block + lid * per_item;
  const uint end = min(begin + per_item, n);
  uint sum = 0;
  for (uint i = begin; i < end; ++i) sum += in[i];
  uint running = group_inclusive_scan(sum, scratch) - sum;
  if (has_offsets) running += block_offsets[get_group_id(0)];
  for (uint i = begin; i < end; ++i) {
    const uint v = in[i];
    out[i] = running;
    running += v;
  }
  // The run holding index n (possibly empty of inputs) writes the total.
  if (begin <= n && n < begin + per_item) out[n] = running;
}
