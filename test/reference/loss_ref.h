// Float64 reference of the training loss L = (1 - lambda) * L1 + lambda * (1 - SSIM), with the SSIM of
// the Inria 3DGS trainer: per channel, an 11x11 Gaussian window (sigma 1.5) applied as one 2D
// correlation with zero padding (conv2d padding=5), C1 = 0.01^2, C2 = 0.03^2, mean over the whole map.
// Images are [H, W, 3] row-major.
#pragma once
#include <vector>

namespace gss::ref {

// Mean |x - y|.
double l1(const std::vector<double>& x, const std::vector<double>& y);

// The SSIM map [H, W, 3] and its mean.
std::vector<double> ssim_map(const std::vector<double>& x, const std::vector<double>& y, int width, int height);
double ssim(const std::vector<double>& x, const std::vector<double>& y, int width, int height);

struct Loss {
  double loss = 0, l1 = 0, ssim = 0;
  std::vector<double> v_render;  // [H, W, 3] dL/dx (empty unless asked for)
};

// x is the render, y the target. The L1 gradient uses sign(0) = 0 (torch's abs backward).
Loss image_loss(const std::vector<double>& x, const std::vector<double>& y, int width, int height,
                double ssim_lambda = 0.2, bool want_grad = true);

}  // namespace gss::ref
