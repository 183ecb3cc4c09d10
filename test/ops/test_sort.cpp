// Scan and radix sort on the device against straightforward host computations.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numeric>
#include <random>
#include <vector>

#include <catch2/catch.hpp>

#include "render/scan.h"
#include "render/sort.h"
#include "runtime/buffer.h"
#include "runtime/context.h"

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

std::vector<uint32_t> device_scan(gss::Context& ctx, const std::vector<uint32_t>& in) {
  gss::Buffer d_in = gss::make_buffer(ctx, "test", in);
  gss::Buffer d_out(ctx, "test", (in.size() + 1) * sizeof(uint32_t));
  gss::exclusive_scan(ctx, d_in, d_out, in.size());
  return d_out.download<uint32_t>(in.size() + 1);
}

struct Pairs {
  std::vector<uint64_t> keys;
  std::vector<uint32_t> values;
};

Pairs device_sort(gss::Context& ctx, const Pairs& in, int key_bits) {
  gss::Buffer k = gss::make_buffer(ctx, "test", in.keys);
  gss::Buffer v = gss::make_buffer(ctx, "test", in.values);
  gss::radix_sort(ctx, k, v, in.keys.size(), key_bits);
  return {k.download<uint64_t>(in.keys.size()), v.download<uint32_t>(in.keys.size())};
}

// Random keys within key_bits, drawn from a small pool so duplicates are common; values = index.
Pairs random_pairs(size_t n, int key_bits, uint32_t seed) {
  std::mt19937_64 rng(seed);
  const uint64_t mask = key_bits >= 64 ? ~uint64_t(0) : (uint64_t(1) << key_bits) - 1;
  std::vector<uint64_t> pool(std::max<size_t>(1, n / 4));
  for (auto& p : pool) p = rng() & mask;
  Pairs p;
  p.keys.resize(n);
  p.values.resize(n);
  for (size_t i = 0; i < n; ++i) {
    p.keys[i] = pool[rng() % pool.size()];
    p.values[i] = uint32_t(i);
  }
  return p;
}

Pairs host_stable_sort(const Pairs& in) {
  std::vector<uint32_t> order(in.keys.size());
  std::iota(order.begin(), order.end(), 0u);
  std::stable_sort(order.begin(), order.end(), [&](uint32_t a, uint32_t b) { return in.keys[a] < in.keys[b]; });
  Pairs out;
  for (uint32_t i : order) {
    out.keys.push_back(in.keys[i]);
    out.values.push_back(in.values[i]);
  }
  return out;
}

}  // namespace

TEST_CASE("exclusive_scan matches std::exclusive_scan", "[kernel]") {
  gss::Context ctx;
  std::mt19937 rng(7);
  for (size_t n : {size_t(0), size_t(1), size_t(255), size_t(256), size_t(257), size_t(4097), size_t(1000003)}) {
    INFO("n = " << n);
    std::vector<uint32_t> in(n);
    for (auto& v : in) v = rng() % 1000;
    std::vector<uint32_t> want(n + 1);
    std::exclusive_scan(in.begin(), in.end(), want.begin(), 0u);
    want[n] = std::accumulate(in.begin(), in.end(), 0u);
    CHECK(device_scan(ctx, in) == want);
  }
}

TEST_CASE("exclusive_scan wraps like uint32 and is repeatable", "[kernel]") {
  gss::Context ctx;
  std::vector<uint32_t> in(300000, 0x9e3779b9u);  // the total wraps many times
  const auto a = device_scan(ctx, in), b = device_scan(ctx, in);
  CHECK(a == b);
  uint32_t run = 0;
  bool ok = true;
  for (size_t i = 0; i <= in.size(); ++i) {
    ok = ok && a[i] == run;
    if (i < in.size()) run += in[i];
  }
  CHECK(ok);
}

TEST_CASE("radix_sort matches std::stable_sort", "[kernel]") {
  gss::Context ctx;
  uint32_t seed = 1;
  for (int key_bits : {1, 8, 33, 44, 64}) {
    for (size_t n : {size_t(0), size_t(1), size_t(2), size_t(255), size_t(1000), size_t(70001), size_t(300000)}) {
      INFO("key_bits = " << key_bits << ", n = " << n);
      const Pairs in = random_pairs(n, key_bits, seed++);
      const Pairs want = host_stable_sort(in);
      const Pairs got = device_sort(ctx, in, key_bits);
      CHECK(got.keys == want.keys);
      CHECK(got.values == want.values);  // values are indices: equal keys kept their order
    }
  }
}

TEST_CASE("radix_sort leaves bits above key_bits alone and releases its scratch", "[kernel]") {
  gss::Context ctx;
  // Already-sorted and reverse-sorted inputs with an odd pass count (33 bits -> 5 passes of 8).
  Pairs in;
  const size_t n = 50000;
  for (size_t i = 0; i < n; ++i) {
    in.keys.push_back((uint64_t(n - i) << 20) & ((uint64_t(1) << 33) - 1));
    in.values.push_back(uint32_t(i));
  }
  const Pairs got = device_sort(ctx, in, 33);
  const Pairs want = host_stable_sort(in);
  CHECK(got.keys == want.keys);
  CHECK(got.values == want.values);
  ctx.finish();
  for (const auto& h : ctx.ledger().holders(gss::Residency::device)) CHECK(h.owner != "sort");
}

TEST_CASE("radix_sort throughput, 1M keys at 44 bits", "[kernel][perf]") {
  gss::Context ctx;
  const size_t n = size_t(1) << 20;
  const Pairs in = random_pairs(n, 44, 99);
  gss::Buffer k = gss::make_buffer(ctx, "test", in.keys);
  gss::Buffer v = gss::make_buffer(ctx, "test", in.values);
  gss::radix_sort(ctx, k, v, n, 44);  // warm-up: kernel builds
  ctx.finish();
  double best = 1e30;
  for (int rep = 0; rep < 15; ++rep) {
    k.upload(in.keys);
    v.upload(in.values);
    ctx.finish();
    const auto t0 = Clock::now();
    gss::radix_sort(ctx, k, v, n, 44);
    ctx.finish();
    best = std::min(best, seconds_since(t0));
  }
  std::printf("radix_sort: %zu keys, 44 bits: %.2f ms, %.1f Mkeys/s\n", n, best * 1e3, n / best / 1e6);
  const auto sorted = k.download<uint64_t>(n);
  CHECK(std::is_sorted(sorted.begin(), sorted.end()));

  const size_t ns = 1000003;
  std::vector<uint32_t> sin(ns, 1);
  gss::Buffer d_in = gss::make_buffer(ctx, "test", sin);
  gss::Buffer d_out(ctx, "test", (ns + 1) * sizeof(uint32_t));
  gss::exclusive_scan(ctx, d_in, d_out, ns);
  ctx.finish();
  best = 1e30;
  for (int rep = 0; rep < 10; ++rep) {
    const auto t0 = Clock::now();
    gss::exclusive_scan(ctx, d_in, d_out, ns);
    ctx.finish();
    best = std::min(best, seconds_since(t0));
  }
  std::printf("exclusive_scan: %zu values: %.3f ms, %.2f GB/s (read + write)\n", ns, best * 1e3,
              2.0 * 4 * ns / best / 1e9);
}
