// Float64 reference of SH colour evaluation (gsplat/Sloan real basis, degree 0..3):
// color = max(SH_degree(normalize(dir)) + 0.5, 0), dir = mean - camera centre.
#pragma once
#include <vector>

namespace gss::ref {

// coeffs [N, K, 3] coefficient-major then RGB (K coefficients stored per Gaussian, K >= (degree+1)^2;
// only the first (degree+1)^2 are used). dirs [N, 3], need not be normalized. Returns colors [N, 3].
std::vector<double> sh_fwd(int degree, int K, const std::vector<double>& coeffs,
                           const std::vector<double>& dirs);

struct ShGrads {
  std::vector<double> v_coeffs;  // [N, K, 3] (zero beyond the degree)
  std::vector<double> v_dirs;    // [N, 3] w.r.t. the unnormalized direction
};

// VJP of sh_fwd; the clamp at 0 passes no gradient where SH + 0.5 < 0 (torch.clamp_min semantics).
ShGrads sh_bwd(int degree, int K, const std::vector<double>& coeffs, const std::vector<double>& dirs,
               const std::vector<double>& v_colors);  // [N, 3]

}  // namespace gss::ref
