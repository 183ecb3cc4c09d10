// Host side of the training loss (cl/loss.cl): L = (1 - lambda) * L1 + lambda * (1 - SSIM) with the
// 3DGS/gsplat SSIM (11x11 Gaussian window, sigma 1.5, zero padding, C1 = 0.01^2, C2 = 0.03^2), forward
// and backward on the device. Means are reduced per row on the device and over rows on the host in
// double, in a fixed order, so two runs give the same bits.
#pragma once
#include <vector>

#include "runtime/buffer.h"
#include "runtime/context.h"

namespace gss {

struct LossResult {
  double loss = 0, l1 = 0, ssim = 0;
  Buffer v_render;  // [H, W, 3] dL/drender (zero bytes when the gradient was not asked for)
};

// A part of a view rendered in parts (image splitting): the images given to image_loss cover the part's
// region plus a halo of at least kLossHalo pixels wherever the region does not touch the view's border;
// the loss terms and the gradient are kept for the region only, and means are taken over the whole view,
// so the parts' losses add up to the view's loss and their gradients are the view's gradient.
struct LossRegion {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // in the given image's pixels, [x0, x1) x [y0, y1)
  double view_pixels = 0;              // pixels of the whole view
};
// The SSIM window's radius, twice: the gradient at a pixel depends on the render that far away.
constexpr int kLossHalo = 10;

// render, target: [H, W, 3] float, row-major. Blocks until the loss value is on the host. With a region,
// l1, ssim and loss are this part's shares of the view's values (they sum over the parts).
LossResult image_loss(Context& ctx, const Buffer& render, const Buffer& target, int width, int height,
                      float ssim_lambda = 0.2f, bool want_grad = true, const LossRegion* region = nullptr);

// Mean SSIM of two host images [H, W, 3] (evaluation; no gradient). When the device budget refuses the
// whole image's loss planes, the mean is taken over horizontal bands instead (2, 4, ... of them, each
// uploaded with kLossHalo rows of context, so every SSIM map value is the whole image's); only the
// order of the double sum over rows changes. Throws OutOfDeviceMemory when even one-row bands are refused.
double ssim(Context& ctx, const std::vector<float>& a, const std::vector<float>& b, int width, int height);

}  // namespace gss
