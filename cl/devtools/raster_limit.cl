// The ceiling a tile rasterizer's forward can approach on this device: the compositing inner loop with
// nothing around it. Each 16x16 work-group composites the same `k` pre-staged Gaussians of its tile at
// every pixel (sigma, exp, alpha clamp and skip, T update, colour); no binning, sorting, early stop,
// local-memory staging or last-contributor bookkeeping. Pairs/s = pixels * k / seconds.

__kernel __attribute__((reqd_work_group_size(GSS_TILE, GSS_TILE, 1))) void raster_limit(
    const __global float4* xy_conic_ab,  // [tiles, k] mean x, y, conic a, b
    const __global float4* conic_c_rest, // [tiles, k] conic c, opacity, red, green
    const int k, const int width,
    __global float* out)                 // [H, W] one number per pixel so nothing is optimized away
{
  const int px = get_global_id(0), py = get_global_id(1);
  const float fx = px + 0.5f, fy = py + 0.5f;
  const int tiles_x = width / GSS_TILE;
  const int tile = (py / GSS_TILE) * tiles_x + px / GSS_TILE;
  const __global float4* p = xy_conic_ab + (size_t)tile * k;
  const __global float4* q = conic_c_rest + (size_t)tile * k;
  float T = 1.f, red = 0.f, green = 0.f, weight = 0.f;
  for (int i = 0; i < k; ++i) {
    const float4 a = p[i], b = q[i];
    const float dx = a.x - fx, dy = a.y - fy;
    const float sigma = 0.5f * (a.z * dx * dx + b.x * dy * dy) + a.w * dx * dy;
    const float alpha = fmin(GSS_ALPHA_MAX, b.y * exp(-sigma));
    if (sigma >= 0.f && alpha >= GSS_ALPHA_MIN) {
      const float w = alpha * T;
      red += b.z * w;
      green += b.w * w;
      weight += w;
      T *= 1.f - alpha;
    }
  }
  out[py * width + px] = red + green + weight + T;
}
