// The OpenCL pipeline against gsplat 1.5.3's reference outputs in ../shared/data/golden (via
// compute_golden, the same code gsscale-golden runs). Tolerances as the foundation issue sets them:
// forward values 1e-4 relative where valid, radii exact except where ceil_margin < 1e-4, pixels 1e-4 where
// threshold_margin > 1e-4, gradients ||a - b|| / ||b|| <= 1e-3 (main group) and 1e-2 (other groups).
#include <catch2/catch.hpp>
#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>

#include "devtools/golden.h"
#include "support/device.h"
#include "support/scenes.h"
#include "support/test_data.h"

using namespace gss;

namespace {

struct GoldenCase {
  GoldenManifest manifest;
  std::map<std::string, NpyArray> computed;
  nlohmann::json json;
  size_t n = 0, cameras = 0;

  explicit GoldenCase(const std::string& dir) : manifest(read_golden_manifest(dir)) {
    computed = compute_golden(test::context(), manifest);
    std::ifstream in(std::filesystem::path(dir) / "manifest.json");
    in >> json;
    n = manifest.find("means")->shape[0];
    cameras = manifest.find("viewmats")->shape[0];
  }
  std::vector<double> golden(const std::string& name) const {
    return read_npy((std::filesystem::path(manifest.dir) / manifest.find(name)->file).string()).to_double();
  }
  std::vector<double> ours(const std::string& name) const { return computed.at(name).to_double(); }
  bool has(const std::string& name) const { return computed.count(name) > 0; }
};

// valid[c * N + i]: the reference's own visibility (radii > 0).
std::vector<bool> reference_valid(const GoldenCase& gc) {
  const std::vector<double> radii = gc.golden("radii");
  std::vector<bool> valid(radii.size() / 2);
  for (size_t i = 0; i < valid.size(); ++i) valid[i] = radii[2 * i] > 0 && radii[2 * i + 1] > 0;
  return valid;
}

// Per-Gaussian rows [.., C, N, k]: each row compared to 1e-4 of its largest entry, valid rows only.
// floor: the smallest scale a row is measured against (colours near the clamp at 0 are sums of O(1) SH
// terms, so float32 gives them an absolute, not relative, error).
void check_rows(const GoldenCase& gc, const std::string& name, const std::vector<bool>& valid, double floor = 1e-6) {
  if (!gc.has(name)) return;
  const std::vector<double> a = gc.ours(name), b = gc.golden(name);
  REQUIRE(a.size() == b.size());
  const size_t rows_per_block = valid.size();
  const size_t width = a.size() / rows_per_block;  // entries per (camera, Gaussian), times leading blocks
  size_t bad = 0, checked = 0;
  // Leading axes (e.g. the SH degree of colors) repeat the [C, N] block.
  const size_t blocks = name == "colors" && gc.manifest.find(name)->shape.size() == 4 ? gc.manifest.find(name)->shape[0] : 1;
  const size_t row = width / blocks;
  for (size_t blk = 0; blk < blocks; ++blk)
    for (size_t r = 0; r < rows_per_block; ++r) {
      if (!valid[r]) continue;
      const size_t base = (blk * rows_per_block + r) * row;
      double scale = floor;
      for (size_t j = 0; j < row; ++j) scale = std::max(scale, std::abs(b[base + j]));
      for (size_t j = 0; j < row; ++j) {
        ++checked;
        if (!(std::abs(a[base + j] - b[base + j]) <= 1e-4 * scale)) ++bad;
      }
    }
  INFO(name << ": " << bad << " of " << checked << " values outside 1e-4 relative");
  CHECK(checked > 0);
  CHECK(bad == 0);
}

// Gradient groups from the manifest ("groups": [{name, range: [a, b)}]); one main group otherwise.
void check_gradient(const GoldenCase& gc, const std::string& name) {
  if (!gc.has(name)) return;
  const std::vector<double> a = gc.ours(name), b = gc.golden(name);
  REQUIRE(a.size() == b.size());
  for (double v : a) REQUIRE(std::isfinite(v));
  const std::vector<size_t>& shape = gc.manifest.find(name)->shape;
  size_t n_axis = 0;
  while (n_axis < shape.size() && shape[n_axis] != gc.n) ++n_axis;
  REQUIRE(n_axis < shape.size());
  size_t inner = 1;
  for (size_t d = n_axis + 1; d < shape.size(); ++d) inner *= shape[d];
  std::vector<std::tuple<std::string, size_t, size_t>> groups;
  if (gc.json.contains("groups"))
    for (const auto& g : gc.json["groups"])
      groups.emplace_back(g["name"].get<std::string>(), g["range"][0].get<size_t>(), g["range"][1].get<size_t>());
  if (groups.empty()) groups.emplace_back("main", 0, gc.n);
  for (const auto& [group, lo, hi] : groups) {
    std::vector<double> ga, gb;
    for (size_t i = 0; i < a.size(); ++i) {
      const size_t g = (i / inner) % gc.n;
      if (g >= lo && g < hi) ga.push_back(a[i]), gb.push_back(b[i]);
    }
    const double err = test::rel_error(ga, gb), tol = group == "main" ? 1e-3 : 1e-2;
    INFO(name << " group " << group << ": ||a-b||/||b|| = " << err);
    CHECK(err <= tol);
  }
}

void check_radii(const GoldenCase& gc) {
  const std::vector<double> a = gc.ours("radii"), b = gc.golden("radii"), margin = gc.golden("ceil_margin");
  REQUIRE(a.size() == b.size());
  size_t mismatches = 0;
  for (size_t i = 0; i < a.size(); ++i)
    if (a[i] != b[i] && margin[i / 2] >= 1e-4) ++mismatches;
  INFO("radii differing away from a ceil() decision: " << mismatches);
  CHECK(mismatches == 0);
}

}  // namespace

TEST_CASE("garden_projection: projection, SH colours and the VJP match gsplat", "[golden]") {
  GSS_REQUIRE_SHARED(dir, "golden/garden_projection");
  const GoldenCase gc(dir);
  const std::vector<bool> valid = reference_valid(gc);
  check_radii(gc);
  for (const char* name : {"means2d", "depths", "conics"}) check_rows(gc, name, valid);
  check_rows(gc, "colors", valid, 0.1);
  check_rows(gc, "covars3d", std::vector<bool>(gc.n, true));
  CHECK(test::max_rel_error(gc.ours("campos"), gc.golden("campos"), 1.0) < 1e-6);
  {  // tiles per Gaussian: exact except where the radius itself may differ
    const std::vector<double> a = gc.ours("tiles_per_gauss"), b = gc.golden("tiles_per_gauss"),
                              margin = gc.golden("ceil_margin");
    size_t bad = 0;
    for (size_t i = 0; i < a.size(); ++i) bad += a[i] != b[i] && margin[i] >= 1e-4;
    CHECK(bad == 0);
  }
  for (const char* name : {"grad_means", "grad_quats", "grad_log_scales", "grad_sh_coeffs"}) check_gradient(gc, name);
}

TEST_CASE("small_raster: binning, sorting, compositing and every gradient match the reference", "[golden]") {
  GSS_REQUIRE_SHARED(dir, "golden/small_raster");
  const GoldenCase gc(dir);
  const std::vector<bool> valid = reference_valid(gc);
  check_radii(gc);
  for (const char* name : {"means2d", "depths", "conics", "opacities_2d"}) check_rows(gc, name, valid);
  check_rows(gc, "colors", valid, 0.1);
  check_rows(gc, "covars3d", std::vector<bool>(gc.n, true));
  CHECK(gc.ours("flatten_ids") == gc.golden("flatten_ids"));
  CHECK(gc.ours("isect_offsets") == gc.golden("isect_offsets"));
  CHECK(gc.ours("depth_order") == gc.golden("depth_order"));
  CHECK(gc.ours("tiles_per_gauss") == gc.golden("tiles_per_gauss"));
  {  // keys: the tile part exactly, the float32 depth bits within a few ulps of the float64 depth rounded
    const auto a = gc.computed.at("isect_ids").to_int64();
    const auto b = read_npy((std::filesystem::path(dir) / "isect_ids.npy").string()).to_int64();
    REQUIRE(a.size() == b.size());
    for (size_t i = 0; i < a.size(); ++i) {
      CHECK((a[i] >> 32) == (b[i] >> 32));
      CHECK(std::abs((a[i] & 0xffffffff) - (b[i] & 0xffffffff)) <= 4);
    }
  }
  {  // pixels away from a 1/255 or 1e-4 decision
    const std::vector<double> margin = gc.golden("threshold_margin");
    const std::vector<double> render = gc.ours("render"), ref_render = gc.golden("render");
    const std::vector<double> alpha = gc.ours("alpha"), ref_alpha = gc.golden("alpha");
    size_t bad = 0, checked = 0;
    for (size_t p = 0; p < margin.size(); ++p) {
      if (!(margin[p] > 1e-4)) continue;
      ++checked;
      for (int c = 0; c < 3; ++c) bad += !(std::abs(render[3 * p + c] - ref_render[3 * p + c]) <= 1e-4);
      bad += !(std::abs(alpha[p] - ref_alpha[p]) <= 1e-4);
    }
    INFO(bad << " pixel values outside 1e-4 of " << checked << " pixels checked");
    CHECK(checked > margin.size() / 2);
    CHECK(bad == 0);
  }
  for (const char* name : {"grad_means2d", "grad_conics", "grad_colors", "grad_opacities", "grad_means", "grad_quats",
                           "grad_log_scales", "grad_opacity_logits", "grad_sh_coeffs"})
    check_gradient(gc, name);
}

TEST_CASE("a golden set asking for an array gsscale cannot compute is refused", "[golden]") {
  GSS_REQUIRE_SHARED(dir, "golden/small_raster");
  const std::filesystem::path tmp = std::filesystem::temp_directory_path() / "gss_golden_unknown";
  std::filesystem::remove_all(tmp);
  std::filesystem::create_directories(tmp);
  nlohmann::json j;
  std::ifstream(std::filesystem::path(dir) / "manifest.json") >> j;
  j["arrays"].push_back({{"name", "mystery"}, {"file", "mystery.npy"}, {"dtype", "float64"}, {"shape", {3}},
                         {"role", "output"}});
  std::ofstream(tmp / "manifest.json") << j.dump();
  CHECK_THROWS_WITH(read_golden_manifest(tmp.string()), Catch::Contains("mystery"));
  std::filesystem::remove_all(tmp);
}
