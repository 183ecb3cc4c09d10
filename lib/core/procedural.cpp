#include "gsscale/procedural.h"

#include <cmath>
#include <random>
#include <string>

#include "gsscale/errors.h"

namespace gss {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kShC0 = 0.28209479177387814;  // Y_0^0, so rgb = 0.5 + C0 * dc

// Uniform floats from mt19937 by explicit arithmetic (std::uniform_real_distribution's algorithm is
// left to the library, so its output may differ between standard libraries).
class Rng {
 public:
  explicit Rng(uint32_t seed) : gen_(seed) {}
  // [0, 1) with 24 random bits: exactly representable as float.
  double uniform() { return static_cast<double>(gen_() >> 8) * (1.0 / 16777216.0); }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }

 private:
  std::mt19937 gen_;
};

void check_degree(int sh_degree, const char* who) {
  if (sh_degree < 0 || sh_degree > 3) {
    throw InputError(std::string(who) + ": SH degree " + std::to_string(sh_degree) + " outside 0..3");
  }
}

// Shared per-Gaussian parameters: log-scales, a random unit-ish quaternion, opacity, higher SH.
void fill_common(Rng& rng, size_t i, double log_scale_lo, double log_scale_hi, GaussianSet* g) {
  for (int a = 0; a < 3; ++a) g->log_scales[i * 3 + a] = static_cast<float>(rng.uniform(log_scale_lo, log_scale_hi));

  // Shoemake's uniform random rotation, then a norm in [0.9, 1.1] so consumers must normalize.
  const double u1 = rng.uniform(), u2 = rng.uniform(), u3 = rng.uniform();
  const double s1 = std::sqrt(1.0 - u1), s2 = std::sqrt(u1);
  const double norm = rng.uniform(0.9, 1.1);
  g->quats[i * 4 + 0] = static_cast<float>(norm * s2 * std::cos(2 * kPi * u3));
  g->quats[i * 4 + 1] = static_cast<float>(norm * s1 * std::sin(2 * kPi * u2));
  g->quats[i * 4 + 2] = static_cast<float>(norm * s1 * std::cos(2 * kPi * u2));
  g->quats[i * 4 + 3] = static_cast<float>(norm * s2 * std::sin(2 * kPi * u3));

  g->opacity_logits[i] = static_cast<float>(rng.uniform(1.0, 3.0));

  // Higher bands: small, shrinking with the band so colours stay mostly in range.
  const int K = sh_coeff_count(g->sh_degree);
  float* sh = &g->sh_coeffs[i * K * 3];  // [K, 3]
  for (int k = 1; k < K; ++k) {
    const int band = k < 4 ? 1 : (k < 9 ? 2 : 3);
    const double amp = 0.25 / band;
    for (int c = 0; c < 3; ++c) sh[k * 3 + c] = static_cast<float>(rng.uniform(-amp, amp));
  }
}

void set_dc(size_t i, const double rgb[3], GaussianSet* g) {
  const int K = sh_coeff_count(g->sh_degree);
  for (int c = 0; c < 3; ++c) g->sh_coeffs[i * K * 3 + c] = static_cast<float>((rgb[c] - 0.5) / kShC0);
}

}  // namespace

GaussianSet make_torus_scene(size_t count, int sh_degree, uint32_t seed) {
  check_degree(sh_degree, "make_torus_scene");
  constexpr double kMajor = 1.0, kMinor = 0.35;
  GaussianSet g;
  g.sh_degree = sh_degree;
  g.resize(count);
  Rng rng(seed);
  for (size_t i = 0; i < count; ++i) {
    const double theta = rng.uniform(0.0, 2 * kPi);  // around the ring
    const double phi = rng.uniform(0.0, 2 * kPi);    // around the tube
    const double rho = kMinor * rng.uniform(0.85, 1.0);  // a thick shell reads better than a filled tube
    const double ring = kMajor + rho * std::cos(phi);
    g.means[i * 3 + 0] = static_cast<float>(ring * std::cos(theta));
    g.means[i * 3 + 1] = static_cast<float>(rho * std::sin(phi));
    g.means[i * 3 + 2] = static_cast<float>(ring * std::sin(theta));

    // Colour wheel around the ring, slightly darker on the inner side of the tube.
    const double shade = 0.85 + 0.15 * std::cos(phi);
    double rgb[3];
    for (int c = 0; c < 3; ++c) rgb[c] = shade * (0.5 + 0.4 * std::cos(theta - 2 * kPi * c / 3.0));
    fill_common(rng, i, std::log(0.02), std::log(0.05), &g);
    set_dc(i, rgb, &g);
  }
  return g;
}

GaussianSet make_random_scene(size_t count, int sh_degree, uint32_t seed) {
  check_degree(sh_degree, "make_random_scene");
  GaussianSet g;
  g.sh_degree = sh_degree;
  g.resize(count);
  Rng rng(seed);
  for (size_t i = 0; i < count; ++i) {
    for (int a = 0; a < 3; ++a) g.means[i * 3 + a] = static_cast<float>(rng.uniform(-1.0, 1.0));
    double rgb[3];
    for (int c = 0; c < 3; ++c) rgb[c] = rng.uniform(0.1, 0.9);
    fill_common(rng, i, std::log(0.01), std::log(0.04), &g);
    set_dc(i, rgb, &g);
  }
  return g;
}

}  // namespace gss
