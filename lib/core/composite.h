// Compositing an RGBA image (straight colour, as Dataset's alpha = "mask" gives it) over a background.
#pragma once
#include <array>

#include "gsscale/image.h"

namespace gss {

// [H, W, 4] -> [H, W, 3]: rgb * a + background * (1 - a), in float, the operations of the dataset's own
// compositing, so the result has the same bits as an image composited on load (straight-alpha files).
// A 3-channel image comes back unchanged.
Image composite_over(const Image& image, const std::array<float, 3>& background);

}  // namespace gss
