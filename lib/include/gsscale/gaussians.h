// Host copy of a Gaussian scene, structure of arrays. The free parameters are stored (log-scales,
// opacity logits, unnormalized quaternions), never the activated values.
#pragma once
#include <cstddef>
#include <vector>

namespace gss {

inline int sh_coeff_count(int sh_degree) { return (sh_degree + 1) * (sh_degree + 1); }

struct GaussianSet {
  int sh_degree = 0;
  std::vector<float> means;           // [N, 3] world frame
  std::vector<float> log_scales;      // [N, 3]
  std::vector<float> quats;           // [N, 4] (w, x, y, z), not necessarily normalized
  std::vector<float> opacity_logits;  // [N]
  std::vector<float> sh_coeffs;       // [N, K, 3] coefficient-major then RGB, K = (sh_degree + 1)^2

  size_t size() const { return opacity_logits.size(); }
  void resize(size_t n) {
    means.resize(n * 3);
    log_scales.resize(n * 3);
    quats.resize(n * 4);
    opacity_logits.resize(n);
    sh_coeffs.resize(n * 3 * sh_coeff_count(sh_degree));
  }
};

}  // namespace gss
