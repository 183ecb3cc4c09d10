#include "bench_host_adam.h"

#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <random>
#include <sstream>
#include <vector>

#include "bench_rows.h"
#include "bench_stream.h"
#include "gsscale/errors.h"
#include "optim/host_adam_kernels.h"
#include "train/host_appearance.h"

namespace gss::bench {

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// The exact replay's arithmetic alone: `moves` moves a call (the last with a gradient, as a touched row's)
// on rows of `width` floats that stay in L1 (32 rows a thread), on the caller's OpenMP team, for about 0.2 s.
// Returns float moves per second: what the divides and square roots allow, whatever the memory does.
double exact_float_moves_per_s(uint32_t width, int moves) {
  constexpr int kRows = 32;
  double total_moves = 0;
  const auto t0 = Clock::now();
#pragma omp parallel reduction(+ : total_moves)
  {
    std::vector<float> p(kRows * width, 0.5f), m(kRows * width, 1e-5f), v(kRows * width, 1e-10f);
    std::vector<float> g(kRows * width, 3e-5f), step_size(width, 1e-3f);
    std::vector<host_adam::MoveConsts> mc(static_cast<size_t>(moves));
    for (int s = 0; s < moves; ++s) mc[size_t(s)] = {step_size.data(), 1e-15f * (0.03f + 0.01f * float(s))};
    const host_adam::RowConsts rc{0.9f, 0.1f, 0.999f, 0.001f, 1e-15f};
    const host_adam::ExactFn exact = host_adam::kernels().exact;
    do {
      for (int rep = 0; rep < 64; ++rep)
        for (int r = 0; r < kRows; ++r) {
          const size_t at = size_t(r) * width;
          exact(p.data() + at, m.data() + at, v.data() + at, g.data() + at, width, rc, mc.data(), moves);
        }
      total_moves += 64.0 * kRows * width * moves;
    } while (seconds_since(t0) < 0.2);
  }
  return total_moves / seconds_since(t0);
}

// One array the floor touches: rows of `row_bytes` bytes.
struct FloorArray {
  char* data;
  size_t row_bytes;
};

// Reads and writes back one row: as one word where it is one (opacity), else 64 bits at a time (rows of
// 8 floats or more are multiples of 8 bytes); never through char, which would alias everything.
inline void touch_row(char* row, size_t bytes, uint64_t zero) {
  if (bytes == 4) {
    uint32_t x;
    std::memcpy(&x, row, 4);
    x ^= uint32_t(zero);
    std::memcpy(row, &x, 4);
  } else if (bytes == 2) {
    uint16_t x;
    std::memcpy(&x, row, 2);
    x = uint16_t(x ^ zero);
    std::memcpy(row, &x, 2);
  } else {
    uint64_t* __restrict w = reinterpret_cast<uint64_t*>(row);
    for (size_t k = 0; k < bytes / 8; ++k) w[k] ^= zero;
  }
}

// Reads and writes back every byte of the given rows of the arrays (a runtime zero xor'ed in, so nothing
// changes and nothing can be optimized away), prefetching eight rows ahead and handing rows to threads
// as the optimizer does; reads the gradient rows and ids; reads and writes the skip counters.
double floor_pass(const std::vector<uint32_t>& moved, const std::vector<FloorArray>& arrays, const float* grads,
                  size_t grad_floats, const std::vector<uint32_t>& ids, std::vector<uint8_t>& counters,
                  uint8_t zero) {
  const auto t0 = Clock::now();
  const long long n = (long long)moved.size();
  uint64_t sink = 0;
#pragma omp parallel reduction(^ : sink)
  {
#pragma omp for schedule(dynamic, 32) nowait
    for (long long j = 0; j < n; ++j) {
      if (j + 8 < n)
        for (const FloorArray& a : arrays)
          for (size_t off = 0; off < a.row_bytes; off += 64) __builtin_prefetch(a.data + moved[j + 8] * a.row_bytes + off, 1);
      for (const FloorArray& a : arrays) touch_row(a.data + moved[j] * a.row_bytes, a.row_bytes, zero);
    }
#pragma omp for schedule(static) nowait
    for (long long k = 0; k < (long long)grad_floats; ++k) {
      uint32_t u;
      std::memcpy(&u, grads + k, 4);
      sink ^= u;
    }
#pragma omp for schedule(static)
    for (long long i = 0; i < (long long)counters.size(); ++i) counters[i] = uint8_t(counters[i] ^ zero);
  }
  for (const uint32_t id : ids) sink ^= id;
  volatile uint64_t keep = sink;
  (void)keep;
  return seconds_since(t0);
}

HostPrecision precision_of(const std::string& s) {
  if (s == "fp32") return HostPrecision::fp32;
  if (s == "fp16") return HostPrecision::fp16;
  if (s == "bf16") return HostPrecision::bf16;
  throw InputError("--precision must be fp32, fp16 or bf16, got '" + s + "'");
}

DeferredMode mode_of(const std::string& s) {
  if (s == "dense") return DeferredMode::dense;
  if (s == "exact") return DeferredMode::exact;
  if (s == "approx") return DeferredMode::approx;
  throw InputError("unknown host Adam mode '" + s + "' (dense, exact, approx)");
}

nlohmann::json run_mode(Context& ctx, const HostAdamBenchOptions& o, const std::string& mode_name) {
  const DeferredMode mode = mode_of(mode_name);
  const HostPrecision prec = precision_of(o.precision);
  const int K = (o.sh_degree + 1) * (o.sh_degree + 1);
  const size_t rows = o.rows, w = size_t(3) * K;
  nlohmann::json row;
  row["mode"] = mode_name;
  row["triad_gbps"] = triad_gbps();

  // The gsplat learning rates; the parameters start as the trainer's do (opacity logit of 0.1, SH small).
  HostAppearance h(ctx, rows, K, mode, AppearanceLrs{5e-2f, 2.5e-3f, 2.5e-3f / 20}, prec);
  std::fill(h.opacity.data(), h.opacity.data() + rows, -2.197f);
  float* sh = h.sh.data();
  for (size_t i = 0; i < rows * w; ++i) sh[i] = float(int(i % 17) - 8) * 0.01f;
  HostAdamTraffic traffic;
  h.traffic = &traffic;

  std::mt19937_64 rng(o.seed);
  const int total = o.warmup + o.steps;
  std::vector<std::vector<uint32_t>> sets(size_t(total) + 2);
  for (auto& s : sets) s = random_rows(rows, o.touched, o.run_length, rng);
  size_t most = 0;
  for (const auto& s : sets) most = std::max(most, s.size());
  // Gradients of 3DGS size (1e-6 .. 1e-4), a fixed pattern: the arithmetic does not depend on them.
  std::vector<float> g_opacity(most), g_sh(most * w);
  for (size_t i = 0; i < g_opacity.size(); ++i) g_opacity[i] = float(int(i % 13) - 6) * 1e-5f;
  for (size_t i = 0; i < g_sh.size(); ++i) g_sh[i] = float(int(i % 29) - 14) * 1e-6f;

  std::vector<float> fwd_opacity(most), fwd_sh(most * w);
  double forward_s = 0;
  std::vector<std::vector<uint32_t>> moved_sets;  // the rows each measured step moved, for the floor
  double replayed_float_moves = 0;                // over the measured steps (deferred modes)
  for (int t = 1; t <= total; ++t) {
    const std::vector<uint32_t>& ids = sets[size_t(t)];
    h.pending.step = t;
    h.pending.ids = ids;
    h.pending.v_opacity.assign(g_opacity.begin(), g_opacity.begin() + std::ptrdiff_t(ids.size()));
    h.pending.v_sh.assign(g_sh.begin(), g_sh.begin() + std::ptrdiff_t(ids.size() * w));
    const bool measured = t > o.warmup;
    if (measured) {
      // As in the trainer: the next view's rows through the pending step, then the step itself.
      const std::vector<uint32_t>& next = sets[size_t(t) + 1];
      const auto t0 = Clock::now();
      h.forward_rows(next, fwd_opacity.data(), fwd_sh.data());
      forward_s += seconds_since(t0);
      std::vector<uint32_t> moved;
      if (mode == DeferredMode::dense) {
        moved.resize(rows);
        for (size_t i = 0; i < rows; ++i) moved[i] = uint32_t(i);
      } else {
        const uint8_t* c = h.adam.counters();
        const size_t mb = host_precision_bytes(prec);
        const char* sh_m = static_cast<const char*>(h.sh_m.raw());
        const char* sh_v = static_cast<const char*>(h.sh_v.raw());
        auto all_zero = [&](const char* a, size_t i) {
          return std::all_of(a + i * w * mb, a + (i + 1) * w * mb, [](char b) { return b == 0; });
        };
        for (size_t i = 0, j = 0; i < rows; ++i) {
          const bool touched = j < ids.size() && ids[j] == i;
          j += touched;
          if (c[i] & HostAdam::ahead) continue;  // exact mode: forward_rows moved it (in place) already
          if (!touched && (c[i] & 0x0F) < HostAdam::max_skips) continue;
          moved.push_back(uint32_t(i));
          // The float moves the kernels will run: an SH row whose moments are still zero replays nothing
          // (deferred_adam.cpp, moments_all_zero); opacity rows are batched and always replay.
          const double row_moves = double(c[i] & 0x0F) + 1;
          const bool zero = all_zero(sh_m, i) && all_zero(sh_v, i);
          replayed_float_moves += row_moves + (zero ? 1.0 : row_moves) * double(w);
        }
      }
      moved_sets.push_back(std::move(moved));
    }
    if (t == o.warmup + 1) traffic.clear();
    h.apply_pending();
  }
  const HostAdamTraffic measured = traffic;

  // The floor, over the same rows in the same order, after the measured steps.
  const size_t mb = host_precision_bytes(prec);
  const std::vector<FloorArray> arrays = {
      {reinterpret_cast<char*>(h.opacity.data()), 4},        {static_cast<char*>(h.opacity_m.raw()), mb},
      {static_cast<char*>(h.opacity_v.raw()), mb},           {reinterpret_cast<char*>(h.sh.data()), w * 4},
      {static_cast<char*>(h.sh_m.raw()), w * mb},            {static_cast<char*>(h.sh_v.raw()), w * mb}};
  std::vector<uint8_t> counters(rows);  // the skip counters both tensors share
  volatile uint8_t zero_source = 0;
  double floor_s = 0;
  for (int t = 0; t < o.steps; ++t) {
    const std::vector<uint32_t>& ids = sets[size_t(o.warmup + 1 + t)];
    floor_s += floor_pass(moved_sets[size_t(t)], arrays, g_sh.data(), ids.size() * (w + 1), ids, counters, zero_source);
  }

  const double per_step_s = measured.seconds / measured.calls;
  const double bytes = double(measured.bytes) / measured.calls;
  row["rows"] = rows;
  row["touched_fraction"] = o.touched;
  row["run_length"] = o.run_length;
  row["precision"] = o.precision;
  row["host_adam_ms"] = per_step_s * 1e3;
  row["host_adam_gbps"] = bytes / per_step_s * 1e-9;
  row["host_adam_vs_triad"] = bytes / per_step_s * 1e-9 / row["triad_gbps"].get<double>();
  row["host_adam_bytes_per_step"] = uint64_t(bytes);
  row["host_adam_rows_per_step"] = {{"touched", measured.touched_rows / uint64_t(measured.calls)},
                                    {"forced", measured.forced_rows / uint64_t(measured.calls)},
                                    {"ahead", measured.ahead_rows / uint64_t(measured.calls)},
                                    {"moved", measured.moved_rows / uint64_t(measured.calls)}};
  row["host_adam_row_moves_per_step"] = measured.row_moves / uint64_t(measured.calls);
  row["floor_ms"] = floor_s * 1e3 / o.steps;
  row["floor_gbps"] = bytes / (floor_s / o.steps) * 1e-9;
  row["floor_vs_triad"] = row["floor_gbps"].get<double>() / row["triad_gbps"].get<double>();
  row["forward_ms"] = forward_s * 1e3 / o.steps;
  std::string ceiling_text;
  if (mode == DeferredMode::exact && measured.moved_rows > 0) {
    // The float moves the step ran at the arithmetic's own rate: the fastest this step could be on this
    // CPU with exact mode's bits, and the GB/s that would read as.
    const int moves = int(std::clamp(std::lround(double(measured.row_moves) / double(measured.moved_rows)), 1L, 16L));
    const double rate = exact_float_moves_per_s(uint32_t(w), moves);
    const double ceiling_s = replayed_float_moves / o.steps / rate;
    row["exact_arithmetic"] = {{"moves_per_call", moves},
                               {"float_moves_per_step", replayed_float_moves / o.steps},
                               {"float_moves_per_s", rate},
                               {"ceiling_ms", ceiling_s * 1e3},
                               {"ceiling_gbps", bytes / ceiling_s * 1e-9},
                               {"ceiling_vs_triad", bytes / ceiling_s * 1e-9 / row["triad_gbps"].get<double>()}};
    char text[160];
    std::snprintf(text, sizeof text, "; arithmetic alone %.2f ms (%.2f x triad, %.2e float moves/s)", ceiling_s * 1e3,
                  row["exact_arithmetic"]["ceiling_vs_triad"].get<double>(), rate);
    ceiling_text = text;
  }
  std::printf("  %-6s %s: %7.2f ms/step %6.2f GB/s (%.2f x triad %.2f GB/s); floor %6.2f ms %6.2f GB/s (%.2f x triad); "
              "forward_rows %.2f ms; %.1f MB, %llu rows, %llu row moves a step%s\n",
              mode_name.c_str(), o.precision.c_str(), per_step_s * 1e3, row["host_adam_gbps"].get<double>(),
              row["host_adam_vs_triad"].get<double>(), row["triad_gbps"].get<double>(), row["floor_ms"].get<double>(),
              row["floor_gbps"].get<double>(), row["floor_vs_triad"].get<double>(), row["forward_ms"].get<double>(),
              bytes * 1e-6, (unsigned long long)(measured.moved_rows / uint64_t(measured.calls)),
              (unsigned long long)(measured.row_moves / uint64_t(measured.calls)), ceiling_text.c_str());
  std::fflush(stdout);
  return row;
}

}  // namespace

nlohmann::json run_host_adam_bench(const std::string& device, const HostAdamBenchOptions& o) {
  if (o.rows == 0 || o.rows > (size_t(1) << 32)) throw InputError("--rows must be in [1, 2^32]");
  if (!(o.touched > 0 && o.touched <= 1)) throw InputError("--touched must be in (0, 1]");
  if (o.run_length < 1) throw InputError("--run-length must be at least 1");
  if (o.steps < 1 || o.warmup < 0) throw InputError("bad --steps/--warmup");
  if (o.sh_degree < 0 || o.sh_degree > 3) throw InputError("--sh-degree must be 0..3");
  Context ctx(device);
  std::printf("host Adam alone: %zu rows (opacity + SH degree %d), %.3f touched a step in runs of %zu, %d threads\n",
              o.rows, o.sh_degree, o.touched, o.run_length, omp_get_max_threads());
  nlohmann::json runs = nlohmann::json::array();
  std::stringstream ss(o.modes);
  std::string m;
  while (std::getline(ss, m, ',')) runs.push_back(run_mode(ctx, o, m));
  nlohmann::json j;
  j["runs"] = runs;
  j["steps"] = {{"warmup", o.warmup}, {"measured", o.steps}};
  return j;
}

}  // namespace gss::bench
