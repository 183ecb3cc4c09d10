// Fuzz target: gss::read_ply (gsscale/ply.h) and the point-cloud reader gss::read_ply_points
// (core/ply_points.h) on one file.
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "core/ply_points.h"
#include "gsscale/ply.h"
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = gss::fuzz::write_scratch("input.ply", data, size);
  gss::fuzz::expect_only_gss_errors([&] {
    const gss::GaussianSet g = gss::read_ply(path);
    if (g.sh_degree < 0 || g.sh_degree > 3) gss::fuzz::finding("SH degree outside 0..3");
    const size_t n = g.size();
    const size_t k = static_cast<size_t>(gss::sh_coeff_count(g.sh_degree));
    if (g.means.size() != 3 * n || g.log_scales.size() != 3 * n || g.quats.size() != 4 * n ||
        g.sh_coeffs.size() != 3 * k * n) {
      gss::fuzz::finding("GaussianSet arrays disagree with its size");
    }
    for (const auto* v : {&g.means, &g.log_scales, &g.quats, &g.opacity_logits, &g.sh_coeffs}) {
      for (float x : *v) {
        if (!std::isfinite(x)) gss::fuzz::finding("read_ply returned a non-finite value");
      }
    }
  });
  gss::fuzz::expect_only_gss_errors([&] {
    const gss::PointCloud cloud = gss::read_ply_points(path);
    if (cloud.rgb.size() != cloud.xyz.size()) gss::fuzz::finding("read_ply_points: colours and positions disagree");
    for (const auto& p : cloud.xyz)
      for (float x : p)
        if (!std::isfinite(x)) gss::fuzz::finding("read_ply_points returned a non-finite coordinate");
  });
  return 0;
}
