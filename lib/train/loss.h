// Host side of the training loss (cl/loss.cl): L = (1 - lambda) * L1 + lambda * (1 - SSIM) with the
// 3DGS/gsplat SSIM (11x11 Gaussian window, sigma 1.5, zero padding, C1 = 0.01^2, C2 = 0.03^2), forward
// and backward on the device. Means are reduced per row on the device and over rows on the host in
// double, in a fixed order, so two runs give the same bits.
#pragma once
#include "runtime/buffer.h"
#include "runtime/context.h"

namespace gss {

struct LossResult {
  double loss = 0, l1 = 0, ssim = 0;
  Buffer v_render;  // [H, W, 3] dL/drender (zero bytes when the gradient was not asked for)
};

// render, target: [H, W, 3] float, row-major. Blocks until the loss value is on the host.
LossResult image_loss(Context& ctx, const Buffer& render, const Buffer& target, int width, int height,
                      float ssim_lambda = 0.2f, bool want_grad = true);

// Mean SSIM of two [H, W, 3] images (evaluation; no gradient).
double ssim(Context& ctx, const Buffer& a, const Buffer& b, int width, int height);

}  // namespace gss
