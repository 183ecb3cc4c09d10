// Training loss L = (1 - lambda) * L1 + lambda * (1 - SSIM) and its gradient on the render.
// SSIM follows the Inria/gsplat trainer: per channel, 11x11 Gaussian window (sigma 1.5) applied as two
// 1D passes, zero padding at the border (torch conv2d padding=5), C1 = 0.01^2, C2 = 0.03^2, and the mean
// of the SSIM map over every pixel and channel.
// Images are [H, W, 3] row-major; the blurred statistics live in planes [P, H, W, 3] (plane-major) so
// each pass reads and writes whole contiguous images.
//
// Forward:  loss_blur_h (5 planes: x, y, x^2, y^2, xy, horizontal pass)
//        -> loss_ssim_map (vertical pass, SSIM map, and the three partials of SSIM the backward needs)
//        -> loss_row_sums (per-row sums of the SSIM map and |x - y|; the host adds the rows in double).
// Backward: loss_grad_h (horizontal pass over the 3 partial planes)
//        -> loss_grad_v (vertical pass, chain rule to the pixel, plus the L1 term).
// The window is symmetric, so the adjoint of a zero-padded blur is the same zero-padded blur of the
// upstream map: the backward reuses the forward's 1D passes.

#define LOSS_RADIUS 5
#define LOSS_C1 (0.01f * 0.01f)
#define LOSS_C2 (0.03f * 0.03f)

// Horizontal pass of the five SSIM statistics. One work-item per pixel (j = column, i = row), all
// three channels; taps outside [0, W) count as zero.
__kernel void loss_blur_h(const __global float* x,  // [H, W, 3] render
                          const __global float* y,  // [H, W, 3] target
                          __constant float* win,    // [11] normalized 1D Gaussian
                          const int width, const int height,
                          __global float* stats)  // [5, H, W, 3]: x, y, x^2, y^2, xy
{
  const int j = get_global_id(0), i = get_global_id(1);
  if (j >= width || i >= height) return;
  const size_t plane = (size_t)width * height;
  const size_t row = (size_t)i * width;
  float3 sx = 0.f, sy = 0.f, sxx = 0.f, syy = 0.f, sxy = 0.f;
  // Fixed tap order keeps every pixel's sum the same bits from run to run.
  for (int k = -LOSS_RADIUS; k <= LOSS_RADIUS; ++k) {
    const int jj = j + k;
    if (jj < 0 || jj >= width) continue;
    const float w = win[k + LOSS_RADIUS];
    const float3 a = vload3(row + jj, x), b = vload3(row + jj, y);
    sx += w * a;
    sy += w * b;
    sxx += w * (a * a);
    syy += w * (b * b);
    sxy += w * (a * b);
  }
  const size_t p = row + j;
  vstore3(sx, p, stats);
  vstore3(sy, p + plane, stats);
  vstore3(sxx, p + 2 * plane, stats);
  vstore3(syy, p + 3 * plane, stats);
  vstore3(sxy, p + 4 * plane, stats);
}

// Vertical pass of the five statistics, then per channel
//   S = (2 mx my + C1)(2 sxy + C2) / ((mx^2 + my^2 + C1)(sxx + syy + C2)),
// with sxx = E[x^2] - mx^2 etc. When want_grad, also the partials of `scale * S` w.r.t. the blurred
// mean mx, E[x^2] and E[xy] (the target's statistics are constants), ready for the adjoint blur.
// One work-item per pixel (j = column, i = row).
__kernel void loss_ssim_map(const __global float* stats,  // [5, H, W, 3] from loss_blur_h
                            __constant float* win,        // [11]
                            const int width, const int height, const int want_grad,
                            const float scale,         // scale = dL/dS per map entry
                            __global float* ssim_map,  // [H, W, 3]
                            __global float* partials)  // [3, H, W, 3]: dL/dmx, dL/dExx, dL/dExy
{
  const int j = get_global_id(0), i = get_global_id(1);
  if (j >= width || i >= height) return;
  const size_t plane = (size_t)width * height;
  float3 mx = 0.f, my = 0.f, exx = 0.f, eyy = 0.f, exy = 0.f;
  for (int k = -LOSS_RADIUS; k <= LOSS_RADIUS; ++k) {
    const int ii = i + k;
    if (ii < 0 || ii >= height) continue;
    const float w = win[k + LOSS_RADIUS];
    const size_t q = (size_t)ii * width + j;
    mx += w * vload3(q, stats);
    my += w * vload3(q + plane, stats);
    exx += w * vload3(q + 2 * plane, stats);
    eyy += w * vload3(q + 3 * plane, stats);
    exy += w * vload3(q + 4 * plane, stats);
  }
  const float3 sxx = exx - mx * mx, syy = eyy - my * my, sxy = exy - mx * my;
  const float3 a1 = 2.f * mx * my + LOSS_C1, a2 = 2.f * sxy + LOSS_C2;
  // b1 >= C1 always; b2 is a sum of variances, >= C2 up to rounding of E[x^2] - mx^2, so no guard is
  // needed for flat or saturated images.
  const float3 b1 = mx * mx + my * my + LOSS_C1, b2 = sxx + syy + LOSS_C2;
  const float3 inv = 1.f / (b1 * b2);
  const float3 s = a1 * a2 * inv;
  const size_t p = (size_t)i * width + j;
  vstore3(s, p, ssim_map);
  if (!want_grad) return;
  // dS/dmx = 2 my (a2 - a1) / (b1 b2) + 2 mx S (1/b2 - 1/b1)   (a1, a2 and b2 all move with mx)
  const float3 d_m = 2.f * my * (a2 - a1) * inv + 2.f * mx * s * (1.f / b2 - 1.f / b1);
  const float3 d_xx = -s / b2;         // E[x^2] only enters b2
  const float3 d_xy = 2.f * a1 * inv;  // E[xy] only enters a2
  vstore3(scale * d_m, p, partials);
  vstore3(scale * d_xx, p + plane, partials);
  vstore3(scale * d_xy, p + 2 * plane, partials);
}

// Per-row sums of the SSIM map and of |x - y|. One work-item per row, columns and channels in order,
// compensated (Kahan) so a long row loses no more than a few ulps; the host adds rows in double.
inline void kahan_add(float v, float* sum, float* comp) {
  const float t = v - *comp;
  const float s = *sum + t;
  *comp = (s - *sum) - t;
  *sum = s;
}

__kernel void loss_row_sums(const __global float* ssim_map,  // [H, W, 3]
                            const __global float* x,         // [H, W, 3]
                            const __global float* y,         // [H, W, 3]
                            const int width, const int height,
                            __global float* row_sums)  // [H, 2]: (sum SSIM, sum |x - y|)
{
  const int i = get_global_id(0);
  if (i >= height) return;
  const size_t begin = (size_t)i * width * 3, end = begin + (size_t)width * 3;
  float s = 0.f, sc = 0.f, l = 0.f, lc = 0.f;
  for (size_t q = begin; q < end; ++q) {
    kahan_add(ssim_map[q], &s, &sc);
    kahan_add(fabs(x[q] - y[q]), &l, &lc);
  }
  row_sums[2 * i] = s;
  row_sums[2 * i + 1] = l;
}

// Horizontal pass of the adjoint blur over the three partial planes. One work-item per pixel.
__kernel void loss_grad_h(const __global float* partials,  // [3, H, W, 3] from loss_ssim_map
                          __constant float* win,           // [11]
                          const int width, const int height,
                          __global float* blurred)  // [3, H, W, 3]
{
  const int j = get_global_id(0), i = get_global_id(1);
  if (j >= width || i >= height) return;
  const size_t plane = (size_t)width * height;
  const size_t row = (size_t)i * width;
  float3 gm = 0.f, gxx = 0.f, gxy = 0.f;
  for (int k = -LOSS_RADIUS; k <= LOSS_RADIUS; ++k) {
    const int jj = j + k;
    if (jj < 0 || jj >= width) continue;
    const float w = win[k + LOSS_RADIUS];
    const size_t q = row + jj;
    gm += w * vload3(q, partials);
    gxx += w * vload3(q + plane, partials);
    gxy += w * vload3(q + 2 * plane, partials);
  }
  const size_t p = row + j;
  vstore3(gm, p, blurred);
  vstore3(gxx, p + plane, blurred);
  vstore3(gxy, p + 2 * plane, blurred);
}

// Vertical pass of the adjoint blur, then the chain rule to the pixel:
//   dL/dx = G*(dL/dmx) + 2 x G*(dL/dExx) + y G*(dL/dExy) + l1_scale * sign(x - y)
// (mx = G*x, Exx = G*x^2, Exy = G*(x y)); sign(0) = 0 as torch's abs backward. One work-item per pixel.
__kernel void loss_grad_v(const __global float* blurred,  // [3, H, W, 3] from loss_grad_h
                          const __global float* x,        // [H, W, 3]
                          const __global float* y,        // [H, W, 3]
                          __constant float* win,          // [11]
                          const int width, const int height,
                          const float l1_scale,      // (1 - lambda) / (H W 3)
                          __global float* v_render)  // [H, W, 3]
{
  const int j = get_global_id(0), i = get_global_id(1);
  if (j >= width || i >= height) return;
  const size_t plane = (size_t)width * height;
  float3 gm = 0.f, gxx = 0.f, gxy = 0.f;
  for (int k = -LOSS_RADIUS; k <= LOSS_RADIUS; ++k) {
    const int ii = i + k;
    if (ii < 0 || ii >= height) continue;
    const float w = win[k + LOSS_RADIUS];
    const size_t q = (size_t)ii * width + j;
    gm += w * vload3(q, blurred);
    gxx += w * vload3(q + plane, blurred);
    gxy += w * vload3(q + 2 * plane, blurred);
  }
  const size_t p = (size_t)i * width + j;
  const float3 a = vload3(p, x), b = vload3(p, y);
  const float3 d = a - b;
  // sign() of OpenCL is 0 at 0 as well, but spell it out: NaN-free and obviously matching torch.
  const float3 sgn = select((float3)(0.f), (float3)(1.f), d > 0.f) - select((float3)(0.f), (float3)(1.f), d < 0.f);
  vstore3(gm + 2.f * a * gxx + b * gxy + l1_scale * sgn, p, v_render);
}
