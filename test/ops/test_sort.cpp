// Scan, radix sort and tile binning on the device against straightforward host computations.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <numeric>
#include <random>
#include <vector>

#include <catch2/catch.hpp>

#include "render/bin.h"
#include "render/scan.h"
#include "reference/bin_ref.h"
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

namespace {

// The gsplat rule, straight from the definition, in double precision.
struct HostBins {
  std::vector<uint32_t> offsets;       // [N + 1]
  std::vector<uint64_t> sorted_keys;   // [M]
  std::vector<uint32_t> sorted_gauss;  // [M]
  std::vector<uint32_t> ranges;        // [T, 2]
};

HostBins host_bins(const std::vector<float>& means, const std::vector<int>& radii, const std::vector<float>& depths,
                   int width, int height) {
  const int tx = (width + 15) / 16, ty = (height + 15) / 16;
  const size_t n = depths.size();
  HostBins h;
  h.offsets.push_back(0);
  struct Isect {
    uint64_t key;
    uint32_t g;
  };
  std::vector<Isect> isects;
  for (size_t g = 0; g < n; ++g) {
    int lo[2] = {0, 0}, hi[2] = {0, 0};
    if (radii[2 * g] > 0 && radii[2 * g + 1] > 0) {
      const int tiles[2] = {tx, ty};
      for (int a = 0; a < 2; ++a) {
        const double m = means[2 * g + a], r = radii[2 * g + a];
        lo[a] = int(std::clamp(std::floor((m - r) / 16.0), 0.0, double(tiles[a])));
        hi[a] = int(std::clamp(std::ceil((m + r) / 16.0), 0.0, double(tiles[a])));
      }
    }
    uint32_t bits;
    std::memcpy(&bits, &depths[g], 4);
    for (int y = lo[1]; y < hi[1]; ++y)
      for (int x = lo[0]; x < hi[0]; ++x) isects.push_back({(uint64_t(y * tx + x) << 32) | bits, uint32_t(g)});
    h.offsets.push_back(uint32_t(isects.size()));
  }
  std::stable_sort(isects.begin(), isects.end(), [](const Isect& a, const Isect& b) { return a.key < b.key; });
  h.ranges.assign(size_t(tx) * ty * 2, 0);
  for (size_t j = 0; j < isects.size(); ++j) {
    h.sorted_keys.push_back(isects[j].key);
    h.sorted_gauss.push_back(isects[j].g);
    const size_t t = isects[j].key >> 32;
    if (j == 0 || (isects[j - 1].key >> 32) != t) h.ranges[2 * t] = uint32_t(j);
    h.ranges[2 * t + 1] = uint32_t(j + 1);
  }
  return h;
}

void check_bins(gss::Context& ctx, const std::vector<float>& means, const std::vector<int>& radii,
                const std::vector<float>& depths, int width, int height) {
  const uint32_t n = uint32_t(depths.size());
  gss::Buffer d_means = gss::make_buffer(ctx, "test", means);
  gss::Buffer d_radii = gss::make_buffer(ctx, "test", radii);
  gss::Buffer d_depths = gss::make_buffer(ctx, "test", depths);
  const gss::BinInputs in{&d_means, &d_radii, &d_depths, nullptr, nullptr, n};
  const gss::TileBins bins = gss::bin_gaussians(ctx, in, width, height, gss::TileCulling::radius_box);
  const HostBins want = host_bins(means, radii, depths, width, height);
  const size_t m = want.sorted_keys.size();
  REQUIRE(bins.tiles_x == (width + 15) / 16);
  REQUIRE(bins.tiles_y == (height + 15) / 16);
  REQUIRE(bins.n_isects == m);
  CHECK(bins.offsets.download<uint32_t>(n + 1) == want.offsets);
  CHECK(bins.sorted_keys.download<uint64_t>(m) == want.sorted_keys);
  // sorted_slots -> slot_gauss gives the Gaussian of each sorted intersection (ties by Gaussian index).
  const auto slots = bins.sorted_slots.download<uint32_t>(m);
  const auto slot_gauss = bins.slot_gauss.download<uint32_t>(m);
  std::vector<uint32_t> gauss(m);
  for (size_t j = 0; j < m; ++j) gauss[j] = slot_gauss.at(slots[j]);
  CHECK(gauss == want.sorted_gauss);
  for (uint32_t g = 0; g < n; ++g) {
    bool ok = true;
    for (uint32_t j = want.offsets[g]; j < want.offsets[g + 1]; ++j) ok = ok && slot_gauss[j] == g;
    if (!ok) FAIL_CHECK("slot_gauss wrong for Gaussian " << g);
  }
  const auto ranges = bins.tile_ranges.download<uint32_t>(want.ranges.size());
  CHECK(ranges == want.ranges);

  // The float64 reference (gsplat's formulation, m / T - r / T) agrees as well; its offsets are
  // cumulative, so empty tiles compare by length only.
  const std::vector<double> means64(means.begin(), means.end()), depths64(depths.begin(), depths.end());
  const gss::ref::TileBins ref = gss::ref::bin_ref(means64, radii, depths64, width, height);
  REQUIRE(ref.isect_ids.size() == m);
  std::vector<uint64_t> ref_keys(ref.isect_ids.begin(), ref.isect_ids.end());
  std::vector<uint32_t> ref_gauss(ref.flatten_ids.begin(), ref.flatten_ids.end());
  CHECK(bins.sorted_keys.download<uint64_t>(m) == ref_keys);
  CHECK(gauss == ref_gauss);
  bool ranges_ok = true;
  for (size_t t = 0; t + 1 < ref.tile_offsets.size(); ++t) {
    const uint32_t len = uint32_t(ref.tile_offsets[t + 1] - ref.tile_offsets[t]);
    ranges_ok = ranges_ok && ranges[2 * t + 1] - ranges[2 * t] == len && (len == 0 || ranges[2 * t] == uint32_t(ref.tile_offsets[t]));
  }
  CHECK(ranges_ok);
}

}  // namespace

TEST_CASE("bin_gaussians matches a host binning", "[kernel]") {
  gss::Context ctx;
  std::mt19937 rng(3);
  SECTION("random Gaussians, some culled, some off-screen, shared depths") {
    const int width = 333, height = 200;  // partial tiles on both axes
    const size_t n = 5000;
    std::uniform_real_distribution<float> ux(-60.f, width + 60.f), uy(-60.f, height + 60.f), ud(0.1f, 50.f);
    std::vector<float> means, depths;
    std::vector<int> radii;
    for (size_t g = 0; g < n; ++g) {
      means.push_back(ux(rng));
      means.push_back(uy(rng));
      const bool culled = rng() % 7 == 0;
      radii.push_back(culled ? 0 : int(1 + rng() % 40));
      radii.push_back(culled ? 0 : int(1 + rng() % 40));
      depths.push_back(g % 10 == 0 ? 5.f : ud(rng));  // equal depths: ties broken by Gaussian index
    }
    check_bins(ctx, means, radii, depths, width, height);
  }
  SECTION("tile boundaries hit exactly, and a residual float rounding would move") {
    // m +- r lands on multiples of 16, and 1e-7 + 16 rounds to 16 in float but not in double.
    std::vector<float> means = {16.f, 32.f, 1e-7f, 40.f, 8.f, 16.f, 31.999998f, 47.f, 100.f, 100.f};
    std::vector<int> radii = {16, 16, 16, 8, 1, 1, 16, 1, 0, 0};
    std::vector<float> depths = {1.f, 2.f, 3.f, 4.f, 5.f};
    check_bins(ctx, means, radii, depths, 64, 64);
  }
  SECTION("nothing visible") {
    std::vector<float> means = {10.f, 10.f, -500.f, 10.f};
    std::vector<int> radii = {0, 0, 3, 3};
    std::vector<float> depths = {1.f, 1.f};
    check_bins(ctx, means, radii, depths, 32, 32);
  }
  SECTION("no Gaussians") { check_bins(ctx, {}, {}, {}, 17, 1); }
}
