#include "bench_device_adam.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <functional>
#include <random>
#include <vector>

#include "bench_rows.h"
#include "bench_stream.h"
#include "gsscale/errors.h"
#include "optim/adam.h"
#include "runtime/buffer.h"
#include "runtime/context.h"

namespace gss::bench {

namespace {

// One tensor's parameters and moments on the device, zeroed, with its gradient.
struct DeviceTensor {
  uint32_t width;
  Buffer p, m, v, g;
  DeviceTensor(Context& ctx, size_t rows, uint32_t width_, size_t grad_rows)
      : width(width_), p(ctx, "bench", rows * width_ * 4), m(ctx, "bench", rows * width_ * 4),
        v(ctx, "bench", rows * width_ * 4), g(ctx, "bench", std::max<size_t>(grad_rows, 1) * width_ * 4) {
    for (Buffer* b : {&p, &m, &v, &g}) b->fill_zero();
  }
};

// Median ms of `repeats` calls of `step(t)` (t = 1, 2, ...: the Adam step), each waited for, after one.
double median_ms(Context& ctx, int repeats, const std::function<void(int)>& step) {
  step(1);
  ctx.finish();
  std::vector<double> ms;
  for (int t = 2; t < repeats + 2; ++t) {
    const auto t0 = std::chrono::steady_clock::now();
    step(t);
    ctx.finish();
    ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
  }
  std::nth_element(ms.begin(), ms.begin() + std::ptrdiff_t(ms.size() / 2), ms.end());
  return ms[ms.size() / 2];
}

nlohmann::json entry(const char* name, double ms, double bytes, double triad) {
  const double gbps = bytes / (ms * 1e-3) * 1e-9;
  std::printf("  %-10s %8.2f ms  %6.1f GB/s  (%.2f x triad %.1f GB/s)\n", name, ms, gbps, gbps / triad, triad);
  return {{"ms", ms}, {"bytes", bytes}, {"gbps", gbps}, {"vs_triad", gbps / triad}};
}

}  // namespace

nlohmann::json run_device_adam_bench(const std::string& device, const DeviceAdamBenchOptions& o) {
  if (o.rows == 0 || o.rows > (size_t(1) << 28)) throw InputError("--rows must be in [1, 2^28]");
  if (!(o.visible >= 0 && o.visible <= 1)) throw InputError("--visible must be in [0, 1]");
  if (o.repeats < 1) throw InputError("--repeats must be at least 1");
  if (o.run_length < 1) throw InputError("--run-length must be at least 1");
  Context ctx(device);
  const double triad = triad_gbps();
  std::printf("device Adam alone: %zu rows, %.3f visible in runs of %zu, median of %d\n", o.rows, o.visible,
              o.run_length, o.repeats);

  // The visible rows' slots in a shuffled compact order (the kernel must not depend on the cull's order).
  std::mt19937_64 rng(1);
  std::vector<int32_t> slot(o.rows, -1);
  std::vector<uint32_t> visible = random_rows(o.rows, o.visible, o.run_length, rng);
  std::shuffle(visible.begin(), visible.end(), rng);
  for (size_t s = 0; s < visible.size(); ++s) slot[visible[s]] = int32_t(s);
  Buffer slots(ctx, "bench", o.rows * 4);
  slots.write(slot.data(), o.rows * 4);

  nlohmann::json j;
  {
    std::vector<DeviceTensor> geometry;
    for (const uint32_t w : {3u, 3u, 4u}) geometry.emplace_back(ctx, o.rows, w, visible.size());
    const double ms = median_ms(ctx, o.repeats, [&](int t) {
      for (DeviceTensor& x : geometry)
        adam_step_slots(ctx, x.p, x.m, x.v, x.g, slots, o.rows, x.width, AdamParams{1.6e-4f}, t);
    });
    j["geometry"] = entry("geometry", ms, double(o.rows) * (10 * 24 + 4) + double(visible.size()) * 10 * 4, triad);
  }
  {
    DeviceTensor opacity(ctx, o.rows, 1, o.rows), sh(ctx, o.rows, 48, o.rows);
    AdamParams sh_params{2.5e-3f};
    sh_params.period = 48;
    sh_params.head = 3;
    sh_params.tail_lr = 2.5e-3f / 20;
    const double ms = median_ms(ctx, o.repeats, [&](int t) {
      adam_step(ctx, opacity.p, opacity.m, opacity.v, opacity.g, o.rows, AdamParams{5e-2f}, t);
      adam_step(ctx, sh.p, sh.m, sh.v, sh.g, o.rows * 48, sh_params, t);
    });
    j["appearance"] = entry("appearance", ms, double(o.rows) * 49 * 28, triad);
  }
  j["rows"] = o.rows;
  j["visible"] = o.visible;
  j["visible_rows"] = visible.size();
  j["run_length"] = o.run_length;
  j["triad_gbps"] = triad;
  return j;
}

}  // namespace gss::bench
