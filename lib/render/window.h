// Host side of cl/window.cl: rendering a tile-aligned window of a view. Image splitting renders a view
// in parts; each part's window is rendered with the whole view's camera and projection, so its pixels
// are the whole render's pixels there.
#pragma once
#include "core/camera.h"
#include "render/project.h"
#include "runtime/context.h"

namespace gss {

// [x0, x1) x [y0, y1) in a view's pixels; empty means the whole view.
struct PixelRect {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  int width() const { return x1 - x0; }
  int height() const { return y1 - y0; }
  bool empty() const { return x1 <= x0 || y1 <= y0; }
  bool operator==(const PixelRect& o) const { return x0 == o.x0 && y0 == o.y0 && x1 == o.x1 && y1 == o.y1; }
};

PixelRect whole_view(const Camera& cam);

// Throws gss::Error unless the window lies inside the view with its origin on the tile grid.
void check_window(const PixelRect& window, const Camera& cam);

// Moves the projection's 2D means into the window's frame and zeroes the radii of the Gaussians whose
// radius box misses the window (the projection's culling rule, applied to the window).
void clip_to_window(Context& ctx, Projection& projection, const PixelRect& window);

cl_int4 rect_arg(const PixelRect& r);

}  // namespace gss
