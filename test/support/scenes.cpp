#include "support/scenes.h"

#include <algorithm>
#include <cmath>
#include <random>

namespace gss::test {

Camera make_camera(int width, int height, float focal) {
  Camera c;
  c.viewmat = {1, 0, 0, 0.05f, 0, 1, 0, -0.02f, 0, 0, 1, 0.1f, 0, 0, 0, 1};
  const float f = focal > 0 ? focal : 0.5f * height / std::tan(0.5f * 60.f * 3.14159265f / 180.f);
  c.fx = c.fy = f;
  c.cx = 0.5f * width;
  c.cy = 0.5f * height;
  c.width = width;
  c.height = height;
  return c;
}

ref::Camera to_ref(const Camera& cam) {
  ref::Camera r;
  for (int i = 0; i < 16; ++i) r.viewmat[i] = cam.viewmat[i];
  r.fx = cam.fx;
  r.fy = cam.fy;
  r.cx = cam.cx;
  r.cy = cam.cy;
  r.width = cam.width;
  r.height = cam.height;
  return r;
}

GaussianSet random_scene(size_t n, int sh_degree, uint32_t seed, const Camera& cam, float lo, float hi) {
  std::mt19937 rng(seed);
  auto uniform = [&](double a, double b) { return a + (b - a) * (rng() / 4294967296.0); };
  auto normal = [&]() {
    const double u1 = std::max(uniform(0, 1), 1e-12), u2 = uniform(0, 1);
    return std::sqrt(-2 * std::log(u1)) * std::cos(2 * M_PI * u2);
  };
  GaussianSet g;
  g.sh_degree = sh_degree;
  g.resize(n);
  const int K = sh_coeff_count(sh_degree);
  for (size_t i = 0; i < n; ++i) {
    const double z = uniform(2, 6);
    const double u = uniform(-0.05, 1.05) * cam.width, v = uniform(-0.05, 1.05) * cam.height;
    // Invert the pinhole model and the camera's translation (its rotation is the identity).
    g.means[3 * i + 0] = float((u - cam.cx) / cam.fx * z - cam.viewmat[3]);
    g.means[3 * i + 1] = float((v - cam.cy) / cam.fy * z - cam.viewmat[7]);
    g.means[3 * i + 2] = float(z - cam.viewmat[11]);
    for (int k = 0; k < 3; ++k) g.log_scales[3 * i + k] = float(uniform(lo, hi));
    for (int k = 0; k < 4; ++k) g.quats[4 * i + k] = float(normal());
    g.opacity_logits[i] = float(1.5 * normal());
    for (int k = 0; k < K; ++k)
      for (int c = 0; c < 3; ++c)
        g.sh_coeffs[(i * K + k) * 3 + c] = float(k == 0 ? uniform(-1.2, 1.2) : 0.2 * normal());
  }
  return g;
}

ref::Scene to_ref(const GaussianSet& g) {
  ref::Scene s;
  s.means = to_double(g.means);
  s.quats = to_double(g.quats);
  s.log_scales = to_double(g.log_scales);
  s.opacity_logits = to_double(g.opacity_logits);
  s.sh_coeffs = to_double(g.sh_coeffs);
  s.K = sh_coeff_count(g.sh_degree);
  s.sh_degree = g.sh_degree;
  return s;
}

std::vector<double> to_double(const std::vector<float>& v) { return std::vector<double>(v.begin(), v.end()); }
std::vector<double> to_double(const std::vector<int>& v) { return std::vector<double>(v.begin(), v.end()); }

std::vector<float> random_normal(size_t n, uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<float> out(n);
  for (size_t i = 0; i < n; ++i) {
    const double u1 = std::max(rng() / 4294967296.0, 1e-12), u2 = rng() / 4294967296.0;
    out[i] = float(std::sqrt(-2 * std::log(u1)) * std::cos(2 * M_PI * u2));
  }
  return out;
}

std::vector<float> random_image(int width, int height, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  std::vector<float> v(size_t(width) * height * 3);
  for (float& x : v) x = u(rng);
  return v;
}

double rel_error(const std::vector<double>& a, const std::vector<double>& b) {
  double num = 0, den = 0;
  for (size_t i = 0; i < std::min(a.size(), b.size()); ++i) {
    num += (a[i] - b[i]) * (a[i] - b[i]);
    den += b[i] * b[i];
  }
  if (a.size() != b.size()) return INFINITY;
  return std::sqrt(num) / std::max(std::sqrt(den), 1e-30);
}

double max_rel_error(const std::vector<double>& a, const std::vector<double>& b, double floor) {
  if (a.size() != b.size()) return INFINITY;
  double m = 0;
  for (size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(a[i] - b[i]) / std::max(std::abs(b[i]), floor));
  return m;
}

bool all_finite(const std::vector<float>& v) {
  return std::all_of(v.begin(), v.end(), [](float x) { return std::isfinite(x); });
}

}  // namespace gss::test
