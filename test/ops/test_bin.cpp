// Tile binning on the device (cl/bin.cl, lib/render/bin.cpp) against a host binning straight from gsplat's
// rule and the float64 reference (test/reference/bin_ref.cpp).
#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include <catch2/catch.hpp>

#include "reference/bin_ref.h"
#include "render/bin.h"
#include "runtime/buffer.h"
#include "runtime/context.h"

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
