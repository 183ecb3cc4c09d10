// The rows a benchmark step touches: a fraction of a model's ids, scattered or in runs of consecutive ids
// as a view of a model in Morton order sees them (TrainConfig::spatial_order; the 1M aerial city's views
// see runs of about 60).
#pragma once
#include <cstddef>
#include <cstdint>
#include <random>
#include <vector>

namespace gss::bench {

// Ascending ids, a fraction p of the rows in runs of `run` consecutive ids with geometric gaps between
// them (mean gap run (1 - p) / p). run 1: each row in with probability p, independently.
std::vector<uint32_t> random_rows(size_t rows, double p, size_t run, std::mt19937_64& rng);

}  // namespace gss::bench
