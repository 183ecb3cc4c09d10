#include "bench_stream.h"

#include <algorithm>
#include <chrono>
#include <vector>

namespace gss::bench {

double triad_gbps(size_t n, int reps) {
  std::vector<double> a(n), b(n), c(n);
  const long long nn = (long long)n;
#pragma omp parallel for schedule(static)
  for (long long i = 0; i < nn; ++i) a[i] = 0, b[i] = 1.0 + double(i % 7), c[i] = 2.0;
  double best = 0;
  const double s = 3.0;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
#pragma omp parallel for schedule(static)
    for (long long i = 0; i < nn; ++i) a[i] = b[i] + s * c[i];
    const double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    best = std::max(best, 3.0 * 8.0 * double(n) / sec * 1e-9);
  }
  volatile double sink = a[n / 2];
  (void)sink;
  return best;
}

}  // namespace gss::bench
