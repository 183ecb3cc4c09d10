// Rendering a window of a view (image splitting renders a view in parts): the projection runs with the
// whole view's camera, so every Gaussian's 2D mean, covariance and colour are the whole view's; this stage
// then moves the 2D means into the window's pixel frame and culls, with the projection's own rule, the
// Gaussians whose radius box misses the window. Binning and rasterization then treat the window as the
// image. The window's origin is a multiple of the tile size, so its tiles are tiles of the whole view.

// Thread mapping: one work-item per Gaussian.
__kernel void window_clip(const uint n,
                          const int4 window,         // (x0, y0, x1, y1) in the view's pixels
                          __global float* means2d,   // [N, 2] in/out: view pixels -> window pixels
                          __global int* radii)       // [N, 2] in/out: (0, 0) where the box misses the window
{
  const uint g = get_global_id(0);
  if (g >= n) return;
  const float2 m = vload2(g, means2d);
  const int2 r = vload2(g, radii);
  // The projection's strict inequalities, against the window instead of [0, W) x [0, H).
  const bool inside = r.x > 0 && m.x + r.x > window.x && m.x - r.x < window.z && m.y + r.y > window.y &&
                      m.y - r.y < window.w;
  if (!inside) vstore2((int2)(0, 0), g, radii);
  vstore2(m - (float2)((float)window.x, (float)window.y), g, means2d);
}
