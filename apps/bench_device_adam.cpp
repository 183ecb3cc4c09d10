#include "bench_device_adam.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <optional>
#include <random>
#include <vector>

#include "bench_rows.h"
#include "bench_stream.h"
#include "gsscale/errors.h"
#include "gsscale/orbit.h"
#include "optim/adam.h"
#include "render/cull_index.h"
#include "runtime/buffer.h"
#include "runtime/context.h"
#include "train/spatial_order.h"

namespace gss::bench {

namespace {

// One tensor's parameters and moments on the device, zeroed, with its gradient.
struct DeviceTensor {
  uint32_t width;
  Buffer p;
  AdamState mv;  // zeroed
  Buffer g;
  DeviceTensor(Context& ctx, size_t rows, uint32_t width_, size_t grad_rows)
      : width(width_),
        p(ctx, "bench", rows * width_ * 4),
        mv(make_adam_state(ctx, rows * width_, "bench")),
        g(ctx, "bench", std::max<size_t>(grad_rows, 1) * width_ * 4) {
    p.fill_zero();
    g.fill_zero();
  }
};

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + std::ptrdiff_t(v.size() / 2), v.end());
  return v[v.size() / 2];
}

// Wall ms of `step` and a device wait.
double timed_ms(Context& ctx, const std::function<void()>& step) {
  const auto t0 = std::chrono::steady_clock::now();
  step();
  ctx.finish();
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Median ms of `repeats` calls of `step(t)` (t = 1, 2, ...: the Adam step), each waited for, after one.
double median_ms(Context& ctx, int repeats, const std::function<void(int)>& step) {
  step(1);
  ctx.finish();
  std::vector<double> ms;
  for (int t = 2; t < repeats + 2; ++t) ms.push_back(timed_ms(ctx, [&] { step(t); }));
  return median(ms);
}

nlohmann::json entry(const char* name, double ms, double bytes, double triad) {
  const double gbps = bytes / (ms * 1e-3) * 1e-9;
  std::printf("  %-10s %8.2f ms  %6.1f GB/s  (%.2f x triad %.1f GB/s)\n", name, ms, gbps, gbps / triad, triad);
  return {{"ms", ms}, {"bytes", bytes}, {"gbps", gbps}, {"vs_triad", gbps / triad}};
}

// The gsscale mode's geometry step with the cull index's check of the moved rows, two ways in turn (one
// step each, so that the machine's drift hits both alike): the three adam_step_slots calls and then the
// index's own pass over the geometry (cull_check), against the means and log-scales in one pass that checks
// the rows it moves (adam_geometry_slots). The geometry is a random cloud in the spatial order the trainer
// gives the ids (so runs of consecutive ids share the index's cells), indexed from one view.
nlohmann::json geometry_and_cull_check(Context& ctx, const DeviceAdamBenchOptions& o, const Buffer& slots,
                                       size_t visible_rows, double triad) {
  std::vector<DeviceTensor> geometry;
  for (const uint32_t w : {3u, 3u, 4u}) geometry.emplace_back(ctx, o.rows, w, visible_rows);
  DeviceTensor &means = geometry[0], &log_scales = geometry[1], &quats = geometry[2];
  // A uniform random cloud, its ids in the trainer's spatial order (morton_order, train/spatial_order.h), with
  // log-scales over six octaves: the index sorts its cells by scale class before the Morton code, so, as
  // in training, a run of consecutive ids spans cells of several classes.
  const float side = float(std::cbrt(double(o.rows)));
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> coord(0.f, side);
  std::uniform_real_distribution<float> octave(-6.f, 0.f);
  std::vector<float> cloud(o.rows * 3), m(o.rows * 3), ls(o.rows * 3), q(o.rows * 4, 0.f);
  for (float& x : cloud) x = coord(rng);
  for (float& x : ls) x = octave(rng) * 0.6931472f;
  const std::vector<uint32_t> order = morton_order(cloud);
  for (size_t i = 0; i < o.rows; ++i) {
    std::copy_n(cloud.begin() + 3 * size_t(order[i]), 3, m.begin() + 3 * i);
    q[4 * i] = 1.f;
  }
  means.p.write(m.data(), m.size() * 4);
  log_scales.p.write(ls.data(), ls.size() * 4);
  quats.p.write(q.data(), q.size() * 4);
  Buffer opacity(ctx, "bench", o.rows * 4);
  opacity.fill_zero();
  const GaussianBuffers g{uint32_t(o.rows), &means.p, &quats.p, &log_scales.p, &opacity};
  const float eye[3] = {0.5f * side, -side, 2.f * side}, target[3] = {0.5f * side, 0.5f * side, 0.f},
              up[3] = {0.f, 0.f, 1.f};
  CullIndex index(true);
  index.cull(ctx, g, look_at(eye, target, up, 320, 240, 60.f));

  auto adam = [&](DeviceTensor& x, int t) {
    adam_step_slots(ctx, x.p, x.mv.exp_avg, x.mv.exp_avg_sq, x.g, slots, o.rows, x.width, AdamParams{1.6e-4f}, t);
  };
  std::vector<double> separate, fused;
  int t = 1;
  for (int r = 0; r <= o.repeats; ++r)
    for (const bool fuse : {false, true}) {
      const double ms = timed_ms(ctx, [&] {
        if (fuse) {
          const std::optional<CellCheck> check = index.moved_rows_check(g);
          adam_geometry_slots(ctx, SlotTensor{means.p, means.mv, means.g, {1.6e-4f}},
                              SlotTensor{log_scales.p, log_scales.mv, log_scales.g, {1.6e-4f}}, slots, o.rows, t,
                              check ? &*check : nullptr);
          adam(quats, t);
          index.geometry_moved(ctx, g, check.has_value());
        } else {
          for (DeviceTensor& x : geometry) adam(x, t);
          index.geometry_moved(ctx, g);
        }
      });
      if (r > 0) (fuse ? fused : separate).push_back(ms);  // the first of each: warm-up
      ++t;
    }
  const double bytes = double(o.rows) * (10 * 24 + 4) + double(visible_rows) * 10 * 4;
  nlohmann::json e;
  e["separate"] = entry("separate", median(separate), bytes, triad);
  e["fused"] = entry("fused", median(fused), bytes, triad);
  e["fused_vs_separate"] = e["fused"]["ms"].get<double>() / e["separate"]["ms"].get<double>();
  std::printf("  (geometry Adam and the cull index's check: fused / separate %.3f)\n",
              e["fused_vs_separate"].get<double>());
  return e;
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
        adam_step_slots(ctx, x.p, x.mv.exp_avg, x.mv.exp_avg_sq, x.g, slots, o.rows, x.width, AdamParams{1.6e-4f}, t);
    });
    j["geometry"] = entry("geometry", ms, double(o.rows) * (10 * 24 + 4) + double(visible.size()) * 10 * 4, triad);
  }
  j["geometry_and_cull_check"] = geometry_and_cull_check(ctx, o, slots, visible.size(), triad);
  {
    DeviceTensor opacity(ctx, o.rows, 1, o.rows), sh(ctx, o.rows, 48, o.rows);
    AdamParams sh_params{2.5e-3f};
    sh_params.period = 48;
    sh_params.head = 3;
    sh_params.tail_lr = 2.5e-3f / 20;
    const double ms = median_ms(ctx, o.repeats, [&](int t) {
      adam_step(ctx, opacity.p, opacity.mv.exp_avg, opacity.mv.exp_avg_sq, opacity.g, o.rows, AdamParams{5e-2f}, t);
      adam_step(ctx, sh.p, sh.mv.exp_avg, sh.mv.exp_avg_sq, sh.g, o.rows * 48, sh_params, t);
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
