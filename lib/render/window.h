// Host side of cl/window.cl: rendering a tile-aligned window of a view. Image splitting renders a view
// in parts; each part's window is rendered with the whole view's camera and projection, so its pixels
// are the whole render's pixels there.
#pragma once
#include "gsscale/camera.h"
#include "render/project.h"
#include "runtime/context.h"

namespace gss {

PixelRect whole_view(const Camera& cam);

// Throws gss::Error unless the window lies inside the view with its origin on the tile grid.
void check_window(const PixelRect& window, const Camera& cam);

// Moves the projection's 2D means into the window's frame and zeroes the radii of the Gaussians whose
// radius box misses the window (the projection's culling rule, applied to the window).
void clip_to_window(Context& ctx, Projection& projection, const PixelRect& window);

cl_int4 rect_arg(const PixelRect& r);

}  // namespace gss
