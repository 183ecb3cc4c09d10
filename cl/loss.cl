// Training loss L = (1 - lambda) * L1 + lambda * (1 - SSIM) and its gradient on the render.
// SSIM follows the Inria/gsplat trainer: per channel, 11x11 Gaussian window (sigma 1.5) applied as two
// 1D passes, zero padding at the border (torch conv2d padding=5), C1 = 0.01^2, C2 = 0.03^2, and the mean
// of the SSIM map over every pixel and channel.
// A view rendered in parts (image splitting) evaluates each part on its region plus a halo of at least
// 2 * 5 pixels: the loss sums and the gradient are then restricted to the region (roi), which makes them
// exactly the whole view's restricted to that region, and the means use the whole view's pixel count.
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
//
// Every pass is elementwise over (pixel, channel) except for the blur taps, so each image row is
// treated as a flat run of L = 3W floats: a horizontal tap k of channel c at pixel j is flat element
// 3j + c + 3k (outside [0, L) exactly when pixel j + k is outside [0, W)). One work-item handles 16
// consecutive floats of one row as a float16 (explicit SIMD for the CPU device; a GPU just runs fat
// work-items); rows and tiles of the image edge take a per-lane path. Sums run in a fixed tap order.

#define LOSS_RADIUS 5
#define LOSS_C1 (0.01f * 0.01f)
#define LOSS_C2 (0.03f * 0.03f)

#define LOSS_V 16  // floats per work-item

// 16 floats of a flat row from element f, zero outside [0, L).
inline float16 row_load(const __global float* row, int f, int L) {
  if (f >= 0 && f + LOSS_V <= L) return vload16(0, row + f);
  float t[LOSS_V];
  for (int l = 0; l < LOSS_V; ++l) t[l] = (f + l >= 0 && f + l < L) ? row[f + l] : 0.f;
  return vload16(0, t);
}

// Stores the first min(16, L - f) floats.
inline void row_store(float16 v, __global float* row, int f, int L) {
  if (f + LOSS_V <= L) {
    vstore16(v, 0, row + f);
    return;
  }
  float t[LOSS_V];
  vstore16(v, 0, t);
  for (int l = 0; f + l < L; ++l) row[f + l] = t[l];
}

// Horizontal pass of the five SSIM statistics; taps outside [0, W) count as zero.
// Work-item (chunk, row): flat elements [16 chunk, 16 chunk + 16) of row i.
__kernel void loss_blur_h(const __global float* x,  // [H, W, 3] render
                          const __global float* y,  // [H, W, 3] target
                          __constant float* win,    // [11] normalized 1D Gaussian
                          const int width, const int height,
                          __global float* stats)  // [5, H, W, 3]: x, y, x^2, y^2, xy
{
  const int L = 3 * width, f = get_global_id(0) * LOSS_V, i = get_global_id(1);
  if (f >= L || i >= height) return;
  const size_t plane = (size_t)L * height, row = (size_t)i * L;
  float16 sx = 0.f, sy = 0.f, sxx = 0.f, syy = 0.f, sxy = 0.f;
  for (int k = -LOSS_RADIUS; k <= LOSS_RADIUS; ++k) {  // fixed tap order
    const float w = win[k + LOSS_RADIUS];
    const float16 a = row_load(x + row, f + 3 * k, L), b = row_load(y + row, f + 3 * k, L);
    sx += w * a;
    sy += w * b;
    sxx += w * (a * a);
    syy += w * (b * b);
    sxy += w * (a * b);
  }
  row_store(sx, stats + row, f, L);
  row_store(sy, stats + plane + row, f, L);
  row_store(sxx, stats + 2 * plane + row, f, L);
  row_store(syy, stats + 3 * plane + row, f, L);
  row_store(sxy, stats + 4 * plane + row, f, L);
}

// Vertical pass of the five statistics, then per channel
//   S = (2 mx my + C1)(2 sxy + C2) / ((mx^2 + my^2 + C1)(sxx + syy + C2)),
// with sxx = E[x^2] - mx^2 etc. When want_grad, also the partials of `scale * S` w.r.t. the blurred
// mean mx, E[x^2] and E[xy] (the target's statistics are constants), ready for the adjoint blur.
__kernel void loss_ssim_map(const __global float* stats,  // [5, H, W, 3] from loss_blur_h
                            __constant float* win,        // [11]
                            const int width, const int height, const int want_grad,
                            const float scale,         // scale = dL/dS per map entry
                            __global float* ssim_map,  // [H, W, 3]
                            __global float* partials)  // [3, H, W, 3]: dL/dmx, dL/dExx, dL/dExy
{
  const int L = 3 * width, f = get_global_id(0) * LOSS_V, i = get_global_id(1);
  if (f >= L || i >= height) return;
  const size_t plane = (size_t)L * height;
  float16 mx = 0.f, my = 0.f, exx = 0.f, eyy = 0.f, exy = 0.f;
  for (int k = -LOSS_RADIUS; k <= LOSS_RADIUS; ++k) {
    const int ii = i + k;
    if (ii < 0 || ii >= height) continue;
    const float w = win[k + LOSS_RADIUS];
    const __global float* q = stats + (size_t)ii * L;
    mx += w * row_load(q, f, L);
    my += w * row_load(q + plane, f, L);
    exx += w * row_load(q + 2 * plane, f, L);
    eyy += w * row_load(q + 3 * plane, f, L);
    exy += w * row_load(q + 4 * plane, f, L);
  }
  const float16 sxx = exx - mx * mx, syy = eyy - my * my, sxy = exy - mx * my;
  const float16 a1 = 2.f * mx * my + LOSS_C1, a2 = 2.f * sxy + LOSS_C2;
  // b1 >= C1 always; b2 is a sum of variances, >= C2 up to rounding of E[x^2] - mx^2, so no guard is
  // needed for flat or saturated images.
  const float16 b1 = mx * mx + my * my + LOSS_C1, b2 = sxx + syy + LOSS_C2;
  const float16 inv = 1.f / (b1 * b2);
  const float16 s = a1 * a2 * inv;
  const size_t row = (size_t)i * L;
  row_store(s, ssim_map + row, f, L);
  if (!want_grad) return;
  // dS/dmx = 2 my (a2 - a1) / (b1 b2) + 2 mx S (1/b2 - 1/b1)   (a1, a2 and b2 all move with mx)
  const float16 d_m = 2.f * my * (a2 - a1) * inv + 2.f * mx * s * (1.f / b2 - 1.f / b1);
  const float16 d_xx = -s / b2;         // E[x^2] only enters b2
  const float16 d_xy = 2.f * a1 * inv;  // E[xy] only enters a2
  row_store(scale * d_m, partials + row, f, L);
  row_store(scale * d_xx, partials + plane + row, f, L);
  row_store(scale * d_xy, partials + 2 * plane + row, f, L);
}

// Per-row sums of the SSIM map and of |x - y|. One work-item per row: 16 compensated (Kahan) lanes over
// the row's flat elements in order, then the lanes in order, so a long row loses no more than a few
// ulps; the host adds rows in double.
inline void kahan_add(float v, float* sum, float* comp) {
  const float t = v - *comp;
  const float s = *sum + t;
  *comp = (s - *sum) - t;
  *sum = s;
}

inline void kahan_add16(float16 v, float16* sum, float16* comp) {
  const float16 t = v - *comp;
  const float16 s = *sum + t;
  *comp = (s - *sum) - t;
  *sum = s;
}

inline float kahan_lanes(float16 sum, float16 comp) {
  float s[LOSS_V], c[LOSS_V];
  vstore16(sum, 0, s);
  vstore16(comp, 0, c);
  float r = 0.f, rc = 0.f;
  for (int l = 0; l < LOSS_V; ++l) {
    kahan_add(s[l], &r, &rc);
    kahan_add(-c[l], &r, &rc);
  }
  return r;
}

// Sums over the region of interest roi = (x0, y0, x1, y1) only (the whole image unless the step renders
// the view in parts; rows outside it sum to zero).
__kernel void loss_row_sums(const __global float* ssim_map,  // [H, W, 3]
                            const __global float* x,         // [H, W, 3]
                            const __global float* y,         // [H, W, 3]
                            const int width, const int height, const int4 roi,
                            __global float* row_sums)  // [H, 2]: (sum SSIM, sum |x - y|)
{
  const int i = get_global_id(0);
  if (i >= height) return;
  const int L = 3 * width;
  const size_t row = (size_t)i * L;
  float16 s = 0.f, sc = 0.f, l = 0.f, lc = 0.f;
  const bool in_rows = i >= roi.y && i < roi.w;
  const int end = 3 * roi.z;
  for (int f = 3 * roi.x; in_rows && f < end; f += LOSS_V) {  // zeros past the region's end add nothing
    kahan_add16(row_load(ssim_map + row, f, end), &s, &sc);
    kahan_add16(fabs(row_load(x + row, f, end) - row_load(y + row, f, end)), &l, &lc);
  }
  row_sums[2 * i] = kahan_lanes(s, sc);
  row_sums[2 * i + 1] = kahan_lanes(l, lc);
}

// Horizontal pass of the adjoint blur over the three partial planes.
__kernel void loss_grad_h(const __global float* partials,  // [3, H, W, 3] from loss_ssim_map
                          __constant float* win,           // [11]
                          const int width, const int height,
                          __global float* blurred)  // [3, H, W, 3]
{
  const int L = 3 * width, f = get_global_id(0) * LOSS_V, i = get_global_id(1);
  if (f >= L || i >= height) return;
  const size_t plane = (size_t)L * height, row = (size_t)i * L;
  float16 gm = 0.f, gxx = 0.f, gxy = 0.f;
  for (int k = -LOSS_RADIUS; k <= LOSS_RADIUS; ++k) {
    const float w = win[k + LOSS_RADIUS];
    const __global float* q = partials + row;
    gm += w * row_load(q, f + 3 * k, L);
    gxx += w * row_load(q + plane, f + 3 * k, L);
    gxy += w * row_load(q + 2 * plane, f + 3 * k, L);
  }
  row_store(gm, blurred + row, f, L);
  row_store(gxx, blurred + plane + row, f, L);
  row_store(gxy, blurred + 2 * plane + row, f, L);
}

// Vertical pass of the adjoint blur, then the chain rule to the pixel:
//   dL/dx = G*(dL/dmx) + 2 x G*(dL/dExx) + y G*(dL/dExy) + l1_scale * sign(x - y)
// (mx = G*x, Exx = G*x^2, Exy = G*(x y)); sign(0) = 0 as torch's abs backward.
__kernel void loss_grad_v(const __global float* blurred,  // [3, H, W, 3] from loss_grad_h
                          const __global float* x,        // [H, W, 3]
                          const __global float* y,        // [H, W, 3]
                          __constant float* win,          // [11]
                          const int width, const int height, const int4 roi,
                          const float l1_scale,      // (1 - lambda) / (pixels of the whole view * 3)
                          __global float* v_render)  // [H, W, 3], zero outside roi
{
  const int L = 3 * width, f = get_global_id(0) * LOSS_V, i = get_global_id(1);
  if (f >= L || i >= height) return;
  const int lo = 3 * roi.x, hi = 3 * roi.z;
  if (i < roi.y || i >= roi.w || f + LOSS_V <= lo || f >= hi) {
    row_store((float16)(0.f), v_render + (size_t)i * L, f, L);
    return;
  }
  const size_t plane = (size_t)L * height;
  float16 gm = 0.f, gxx = 0.f, gxy = 0.f;
  for (int k = -LOSS_RADIUS; k <= LOSS_RADIUS; ++k) {
    const int ii = i + k;
    if (ii < 0 || ii >= height) continue;
    const float w = win[k + LOSS_RADIUS];
    const __global float* q = blurred + (size_t)ii * L;
    gm += w * row_load(q, f, L);
    gxx += w * row_load(q + plane, f, L);
    gxy += w * row_load(q + 2 * plane, f, L);
  }
  const size_t row = (size_t)i * L;
  const float16 a = row_load(x + row, f, L), b = row_load(y + row, f, L);
  const float16 d = a - b;
  // sign() of OpenCL is 0 at 0 as well, but spell it out: NaN-free and obviously matching torch.
  const float16 sgn = select((float16)(0.f), (float16)(1.f), d > 0.f) - select((float16)(0.f), (float16)(1.f), d < 0.f);
  float16 g = gm + 2.f * a * gxx + b * gxy + l1_scale * sgn;
  if (f < lo || f + LOSS_V > hi) {  // straddles the region's edge: lanes outside it get zero
    const int16 e = (int16)(0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15) + f;
    g = select((float16)(0.f), g, e >= lo && e < hi);
  }
  row_store(g, v_render + row, f, L);
}
