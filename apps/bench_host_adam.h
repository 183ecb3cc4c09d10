// `gsscale-bench host-adam`: the host Adam of gsscale mode alone, through HostAppearance::apply_pending as
// the trainer calls it (opacity, one float a row, then SH, 3K floats, in mapped host arrays), on `rows`
// Gaussians of which a fresh random `touched` fraction has a gradient each step (the aerial city's views
// see 6.8% of the Gaussians), scattered over the ids (`run_length` 1: a model in the points' order) or in
// runs of `run_length` consecutive ids (a view of a model in Morton order, TrainConfig::spatial_order).
// Per mode: HostAdamTraffic's time and bytes, the same process's STREAM triad right before, the
// forwarding of the next step's rows, and a floor: the bytes the step counts, read and written once in
// the same order with the same prefetching and threads but no arithmetic, i.e. what this access pattern
// costs on this machine.
#pragma once
#include <nlohmann/json.hpp>

#include <cstdint>
#include <string>

namespace gss::bench {

struct HostAdamBenchOptions {
  size_t rows = 1000000;
  double touched = 0.068;
  size_t run_length = 1;
  int warmup = 20, steps = 20;
  int sh_degree = 3;
  std::string modes = "dense,exact,approx";
  std::string precision = "fp32";  // moment storage: fp32, fp16, bf16
  uint32_t seed = 1;
};

// One entry per mode under "runs"; prints a line per mode.
nlohmann::json run_host_adam_bench(const std::string& device, const HostAdamBenchOptions& o);

}  // namespace gss::bench
