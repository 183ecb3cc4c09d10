// Finite-difference helpers for checking the references' hand-derived gradients.
#pragma once
#include <algorithm>
#include <cmath>
#include <functional>
#include <vector>

namespace gss::test {

// Central differences of f over every entry of x (x is perturbed in place and restored).
inline std::vector<double> central_differences(std::vector<double>& x, const std::function<double()>& f, double h) {
  std::vector<double> g(x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    const double x0 = x[i];
    x[i] = x0 + h;
    const double fp = f();
    x[i] = x0 - h;
    const double fm = f();
    x[i] = x0;
    g[i] = (fp - fm) / (2 * h);
  }
  return g;
}

// max |a - b| relative to max |b|: a scale-aware componentwise check.
inline double max_error_over_max(const std::vector<double>& a, const std::vector<double>& b) {
  double m = 0, s = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    m = std::max(m, std::abs(a[i] - b[i]));
    s = std::max(s, std::abs(b[i]));
  }
  return m / std::max(s, 1e-300);
}

}  // namespace gss::test
