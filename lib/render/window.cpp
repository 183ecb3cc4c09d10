#include "render/window.h"

#include <string>

#include "gsscale/errors.h"
#include "render/bin.h"

namespace gss {

PixelRect whole_view(const Camera& cam) { return {0, 0, cam.width, cam.height}; }

void check_window(const PixelRect& w, const Camera& cam) {
  if (w.empty() || w.x0 < 0 || w.y0 < 0 || w.x1 > cam.width || w.y1 > cam.height || w.x0 % kTileSize != 0 ||
      w.y0 % kTileSize != 0)
    throw Error("render window [" + std::to_string(w.x0) + ", " + std::to_string(w.x1) + ") x [" +
                std::to_string(w.y0) + ", " + std::to_string(w.y1) + ") is not a tile-aligned part of a " +
                std::to_string(cam.width) + "x" + std::to_string(cam.height) + " view");
}

void clip_to_window(Context& ctx, Projection& p, const PixelRect& window) {
  if (p.n == 0) return;
  cl_kernel k = ctx.impl().kernel("window.cl", "window_clip");
  set_kernel_args(k, cl_uint(p.n), rect_arg(window), p.means2d.mem(), p.radii.mem());
  const size_t global = p.n;
  enqueue_kernel(ctx.compute_queue(), k, "window_clip", 1, &global, nullptr);
}

cl_int4 rect_arg(const PixelRect& r) { return cl_int4{{r.x0, r.y0, r.x1, r.y1}}; }

}  // namespace gss
