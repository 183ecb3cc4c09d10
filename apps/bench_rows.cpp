#include "bench_rows.h"

#include <algorithm>

namespace gss::bench {

std::vector<uint32_t> random_rows(size_t rows, double p, size_t run, std::mt19937_64& rng) {
  std::vector<uint32_t> ids;
  if (p <= 0) return ids;
  std::geometric_distribution<size_t> gap(p >= 1 ? 1.0 : p / (p + double(run) * (1 - p)));
  for (size_t i = gap(rng); i < rows; i += gap(rng))
    for (size_t end = std::min(rows, i + run); i < end; ++i) ids.push_back(uint32_t(i));
  return ids;
}

}  // namespace gss::bench
