#include "train/loss.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "gsscale/errors.h"

namespace gss {
namespace {

constexpr int kWindow = 11;
constexpr double kSigma = 1.5;

// The normalized 1D Gaussian the Inria trainer builds (exp(-(k - 5)^2 / (2 sigma^2)) / sum); computed
// in double and rounded once so the taps are the nearest floats to the exact weights.
std::vector<float> gaussian_window() {
  std::vector<double> w(kWindow);
  double sum = 0;
  for (int k = 0; k < kWindow; ++k) {
    const double d = k - kWindow / 2;
    w[k] = std::exp(-d * d / (2 * kSigma * kSigma));
    sum += w[k];
  }
  std::vector<float> out(kWindow);
  for (int k = 0; k < kWindow; ++k) out[k] = float(w[k] / sum);
  return out;
}

}  // namespace

LossResult image_loss(Context& ctx, const Buffer& render, const Buffer& target, int width, int height,
                      float ssim_lambda, bool want_grad, const LossRegion* region) {
  if (width <= 0 || height <= 0) throw Error("image_loss: empty image");
  const size_t pixels = size_t(width) * height;
  const size_t values = pixels * 3;
  const LossRegion whole{0, 0, width, height, double(pixels)};
  const LossRegion& r = region ? *region : whole;
  if (r.x0 < 0 || r.y0 < 0 || r.x1 > width || r.y1 > height || r.x0 >= r.x1 || r.y0 >= r.y1 ||
      !(r.view_pixels >= double(r.x1 - r.x0) * (r.y1 - r.y0)))
    throw Error("image_loss: region [" + std::to_string(r.x0) + ", " + std::to_string(r.x1) + ") x [" +
                std::to_string(r.y0) + ", " + std::to_string(r.y1) + ") does not fit a " + std::to_string(width) +
                "x" + std::to_string(height) + " image and its view");
  const double view_values = 3 * r.view_pixels;
  const cl_int4 roi = {{r.x0, r.y0, r.x1, r.y1}};
  if (render.bytes() < values * sizeof(float) || target.bytes() < values * sizeof(float))
    throw Error("image_loss: render/target smaller than " + std::to_string(width) + "x" + std::to_string(height) +
                "x3 floats");

  const Buffer win = make_buffer(ctx, "loss", gaussian_window());
  Buffer stats(ctx, "loss", 5 * values * sizeof(float));
  Buffer ssim_map(ctx, "loss", values * sizeof(float));
  Buffer partials(ctx, "loss", want_grad ? 3 * values * sizeof(float) : 0);
  Buffer row_sums(ctx, "loss", size_t(height) * 2 * sizeof(float));

  // One work-item per 16 consecutive floats of a flat [W * 3] row (LOSS_V in loss.cl).
  const size_t global2[2] = {(size_t(width) * 3 + 15) / 16, size_t(height)};
  const cl_int w = width, h = height;
  // Every SSIM map entry enters the loss as -lambda / count (L = ... + lambda (1 - mean S)).
  const float ssim_scale = float(-double(ssim_lambda) / view_values);

  cl_kernel kh = ctx.impl().kernel("loss.cl", "loss_blur_h");
  set_kernel_args(kh, render.mem(), target.mem(), win.mem(), w, h, stats.mem());
  enqueue_kernel(ctx.compute_queue(), kh, "loss_blur_h", 2, global2, nullptr);

  cl_kernel km = ctx.impl().kernel("loss.cl", "loss_ssim_map");
  set_kernel_args(km, stats.mem(), win.mem(), w, h, cl_int(want_grad ? 1 : 0), ssim_scale, ssim_map.mem(),
                  partials.mem());
  enqueue_kernel(ctx.compute_queue(), km, "loss_ssim_map", 2, global2, nullptr);

  cl_kernel kr = ctx.impl().kernel("loss.cl", "loss_row_sums");
  set_kernel_args(kr, ssim_map.mem(), render.mem(), target.mem(), w, h, roi, row_sums.mem());
  const size_t rows = size_t(height);
  enqueue_kernel(ctx.compute_queue(), kr, "loss_row_sums", 1, &rows, nullptr);

  LossResult out;
  if (want_grad) {
    // The horizontal adjoint pass reuses the statistics buffer's first three planes as scratch.
    cl_kernel gh = ctx.impl().kernel("loss.cl", "loss_grad_h");
    set_kernel_args(gh, partials.mem(), win.mem(), w, h, stats.mem());
    enqueue_kernel(ctx.compute_queue(), gh, "loss_grad_h", 2, global2, nullptr);

    out.v_render = Buffer(ctx, "gradients", values * sizeof(float));
    const float l1_scale = float((1.0 - double(ssim_lambda)) / view_values);
    cl_kernel gv = ctx.impl().kernel("loss.cl", "loss_grad_v");
    set_kernel_args(gv, stats.mem(), render.mem(), target.mem(), win.mem(), w, h, roi, l1_scale, out.v_render.mem());
    enqueue_kernel(ctx.compute_queue(), gv, "loss_grad_v", 2, global2, nullptr);
  }

  // Blocking read after the kernels above; rows are added in order in double.
  const std::vector<float> sums = row_sums.download<float>(size_t(height) * 2);
  double s = 0, l = 0;
  for (int i = 0; i < height; ++i) {
    s += sums[2 * i];
    l += sums[2 * i + 1];
  }
  out.ssim = s / view_values;
  out.l1 = l / view_values;
  // 1 - SSIM of the view is the sum over its parts of (share of the pixels - share of the SSIM sum).
  const double share = 3.0 * (r.x1 - r.x0) * (r.y1 - r.y0) / view_values;
  out.loss = (1.0 - double(ssim_lambda)) * out.l1 + double(ssim_lambda) * (share - out.ssim);
  return out;
}

double ssim(Context& ctx, const std::vector<float>& a, const std::vector<float>& b, int width, int height) {
  const size_t row = size_t(width) * 3;
  if (width <= 0 || height <= 0 || a.size() != row * height || b.size() != a.size())
    throw Error("ssim: the images are not both " + std::to_string(width) + "x" + std::to_string(height) + "x3");
  const auto upload_rows = [&](const std::vector<float>& image, int lo, int hi) {
    Buffer b(ctx, "eval", size_t(hi - lo) * row * sizeof(float));
    b.write(image.data() + size_t(lo) * row, b.bytes());
    return b;
  };
  for (int bands = 1;; bands *= 2) {
    const int band_rows = (height + bands - 1) / bands;
    try {
      double sum = 0;
      for (int y0 = 0; y0 < height; y0 += band_rows) {
        const int y1 = std::min(height, y0 + band_rows);
        const int lo = std::max(0, y0 - kLossHalo), hi = std::min(height, y1 + kLossHalo);
        const Buffer band_a = upload_rows(a, lo, hi), band_b = upload_rows(b, lo, hi);
        const LossRegion region{0, y0 - lo, width, y1 - lo, double(width) * height};
        sum += image_loss(ctx, band_a, band_b, width, hi - lo, 0.2f, false, &region).ssim;
      }
      return sum;
    } catch (const OutOfDeviceMemory&) {
      if (band_rows <= 1) throw;
    }
  }
}

}  // namespace gss
