// The host memory ceiling the benchmarks compare with: OpenMP STREAM triad a[i] = b[i] + s * c[i] over
// doubles (3 x 128 MiB by default, far beyond the caches), static schedule, bytes counted as STREAM does:
// 3 * 8 per element (no write-allocate). Best of `reps`.
#pragma once
#include <cstddef>

namespace gss::bench {

double triad_gbps(size_t n = size_t(16) << 20, int reps = 10);

}  // namespace gss::bench
