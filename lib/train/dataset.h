// Dataset internals shared by the loader and its tests (the public gss::Dataset: gsscale/dataset.h).
#pragma once
#include "gsscale/dataset.h"
#include "gsscale/image.h"

namespace gss {

// Area-average resampling of [H, W, C] to [out_h, out_w, C]: each output pixel is the mean of the source
// area it covers (fractional edges weighted), so an integer factor is an exact N×N box filter.
Image resize_area(const Image& src, int out_w, int out_h);

}  // namespace gss
