// The host Adam's per-instruction-set code (lib/optim/host_adam_kernels.h) with 16-bit moments: the
// vectorized storage conversions against host_precision.h's per-value forms, and whole optimizer runs
// with fp16/bf16 moments at every instruction set and thread count (fp32 runs: test_deferred_adam.cpp).
#include <catch2/catch.hpp>

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "optim/deferred_adam.h"
#include "optim/host_adam_kernels.h"

using namespace gss;

namespace {

// Floats that exercise every branch of the conversions: zeros, fp16 subnormal and normal range edges,
// the saturation threshold, bf16 rounding ties, infinities, NaNs with payloads, and a stride through all
// bit patterns.
std::vector<float> conversion_inputs() {
  std::vector<float> x = {0.f, -0.f, 0x1p-25f, 0x1p-24f, 3 * 0x1p-25f, 0x1p-14f, 0x1.ffcp-15f, 65504.f, 65519.f,
                          65520.f, 1e30f, std::numeric_limits<float>::max(), std::numeric_limits<float>::denorm_min(),
                          std::numeric_limits<float>::min(), 1.f + 0x1p-8f, 1.f + 3 * 0x1p-8f, 1.f + 0x1p-11f,
                          std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity()};
  for (const uint32_t nan : {0x7fc00000u, 0x7f800001u, 0xffc12345u, 0x7fffffffu}) x.push_back(half_bits::float_of(nan));
  for (uint64_t u = 0; u < (uint64_t(1) << 32); u += 4093) x.push_back(half_bits::float_of(uint32_t(u)));
  const size_t n = x.size();
  for (size_t i = 0; i < n; ++i) x.push_back(-x[i]);
  return x;
}

bool same_bits(const void* a, const void* b, size_t bytes) { return std::memcmp(a, b, bytes) == 0; }

struct State16 {
  std::vector<float> p;
  std::vector<uint16_t> m, v;
};

}  // namespace

TEST_CASE("16-bit moment conversions give the same bits at every instruction set", "[train][optim]") {
  const HostPrecision prec = GENERATE(HostPrecision::fp16, HostPrecision::bf16);
  const MomentKind kind = GENERATE(MomentKind::first, MomentKind::second);
  const std::vector<float> x = conversion_inputs();
  std::vector<uint16_t> h(0x10000);
  for (uint32_t i = 0; i < 0x10000; ++i) h[i] = uint16_t(i);
  // The per-value forms, one value at a time.
  std::vector<uint16_t> want_enc(x.size());
  std::vector<float> want_dec(h.size());
  for (size_t i = 0; i < x.size(); ++i) {
    if (prec == HostPrecision::bf16) want_enc[i] = half_bits::bf16_from_float(x[i]);
    else want_enc[i] = half_bits::fp16_from_float((kind == MomentKind::second ? std::sqrt(x[i]) : x[i]) * kFp16MomentScale);
  }
  for (size_t i = 0; i < h.size(); ++i) {
    if (prec == HostPrecision::bf16) {
      want_dec[i] = half_bits::float_from_bf16(h[i]);
    } else {
      const float y = half_bits::float_from_fp16(h[i]) * (1.f / kFp16MomentScale);
      want_dec[i] = kind == MomentKind::second ? y * y : y;
    }
  }
  for (int level = 0; level <= host_adam::best_simd_level(); ++level) {
    INFO("simd level " << level);
    host_adam::set_simd_level(level);
    std::vector<uint16_t> enc(x.size());
    std::vector<float> dec(h.size());
    // In rows of 49 (an SH row and more), as the optimizer calls them: vector bodies and tails.
    for (size_t i = 0; i < x.size(); i += 49)
      host_adam::kernels().encode(x.data() + i, enc.data() + i, uint32_t(std::min<size_t>(49, x.size() - i)), prec, kind);
    for (size_t i = 0; i < h.size(); i += 49)
      host_adam::kernels().decode(h.data() + i, dec.data() + i, uint32_t(std::min<size_t>(49, h.size() - i)), prec, kind);
    CHECK(same_bits(enc.data(), want_enc.data(), enc.size() * 2));
    CHECK(same_bits(dec.data(), want_dec.data(), dec.size() * 4));
    // The header's bulk forms too (HostArray uses them).
    std::vector<uint16_t> bulk(x.size());
    encode_moments(x.data(), bulk.data(), x.size(), prec, kind);
    CHECK(same_bits(bulk.data(), want_enc.data(), bulk.size() * 2));
  }
  host_adam::set_simd_level(host_adam::best_simd_level());
}

TEST_CASE("16-bit moments: the same bits for any thread count and instruction set", "[train][optim]") {
  const HostPrecision prec = GENERATE(HostPrecision::fp16, HostPrecision::bf16);
  const DeferredMode mode = GENERATE(DeferredMode::dense, DeferredMode::exact, DeferredMode::approx);
  const uint32_t width = GENERATE(49u, 1u);
  const size_t rows = width == 1 ? 70000 : 3000;  // above the size where the loops start threads
  // The steps' touched rows and gradients, drawn once for all runs.
  constexpr int steps = 30;  // > 16: forced rows
  std::mt19937 rng(5);
  std::normal_distribution<float> n01(0.f, 1.f);
  std::bernoulli_distribution touch(0.1);
  std::vector<float> p0(rows * width);
  for (float& x : p0) x = n01(rng);
  std::vector<std::vector<uint32_t>> ids(steps);
  std::vector<std::vector<float>> grads(steps);
  for (int t = 0; t < steps; ++t) {
    for (size_t i = 0; i < rows; ++i)
      if (touch(rng)) ids[t].push_back(uint32_t(i));
    for (size_t k = 0; k < ids[t].size() * width; ++k) grads[t].push_back(1e-4f * n01(rng));
  }
  auto run = [&](int threads, int level) {
    omp_set_num_threads(threads);
    HostAdam::set_simd_level(level);
    HostAdamConfig c;
    c.width = width;
    c.mode = mode;
    c.moments = prec;
    HostAdam a(c, rows);
    State16 s{p0, std::vector<uint16_t>(rows * width, 0), std::vector<uint16_t>(rows * width, 0)};
    for (int t = 1; t <= steps; ++t)
      a.step(s.p.data(), s.m.data(), s.v.data(), ids[t - 1].data(), grads[t - 1].data(), ids[t - 1].size(), t, 1e-2f);
    a.flush(s.p.data(), s.m.data(), s.v.data());
    return s;
  };
  const State16 base = run(1, 0);
  // Every instruction set on one thread, then the widest on two.
  const int best = host_adam::best_simd_level();
  for (int run_index = 1; run_index <= best + 1; ++run_index) {
    const int level = std::min(run_index, best), threads = run_index > best ? 2 : 1;
    INFO("threads " << threads << ", simd level " << level);
    const State16 other = run(threads, level);
    CHECK(same_bits(other.p.data(), base.p.data(), base.p.size() * 4));
    CHECK(other.m == base.m);
    CHECK(other.v == base.v);
  }
  HostAdam::set_simd_level(host_adam::best_simd_level());
  omp_set_num_threads(omp_get_num_procs());
}
