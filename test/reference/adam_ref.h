// Float64 reference of one torch.optim.Adam step (default formula: no amsgrad, no weight decay).
#pragma once
#include <vector>

namespace gss::ref {

struct Adam {
  double lr;
  double beta1 = 0.9, beta2 = 0.999, eps = 1e-15;
};

// In place on param, exp_avg, exp_avg_sq (all the size of grad); step is 1-based:
//   m = b1 m + (1-b1) g;  v = b2 v + (1-b2) g^2;
//   p -= lr / (1 - b1^step) * m / (sqrt(v) / sqrt(1 - b2^step) + eps).
void adam_step(std::vector<double>& param, std::vector<double>& exp_avg, std::vector<double>& exp_avg_sq,
               const std::vector<double>& grad, const Adam& a, int step);

}  // namespace gss::ref
