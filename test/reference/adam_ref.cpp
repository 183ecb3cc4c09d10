// Plain-loop float64 Adam, the formula of torch.optim.Adam's _single_tensor_adam written out. The kernels
// evaluate the same function in Kingma & Ba's order (lib/optim/adam.h): equal up to float rounding.
#include "reference/adam_ref.h"

#include <cmath>

namespace gss::ref {

void adam_step(std::vector<double>& param, std::vector<double>& exp_avg, std::vector<double>& exp_avg_sq,
               const std::vector<double>& grad, const Adam& a, int step) {
  const double bc1 = 1.0 - std::pow(a.beta1, step);
  const double bc2_sqrt = std::sqrt(1.0 - std::pow(a.beta2, step));
  for (size_t i = 0; i < grad.size(); ++i) {
    const double g = grad[i];
    exp_avg[i] = a.beta1 * exp_avg[i] + (1.0 - a.beta1) * g;
    exp_avg_sq[i] = a.beta2 * exp_avg_sq[i] + (1.0 - a.beta2) * g * g;
    const double denom = std::sqrt(exp_avg_sq[i]) / bc2_sqrt + a.eps;
    param[i] -= a.lr / bc1 * exp_avg[i] / denom;
  }
}

}  // namespace gss::ref
