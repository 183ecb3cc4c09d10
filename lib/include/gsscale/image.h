// gss::Image: a host image [H, W, C] of floats, and image files through OpenImageIO
// (gss::read_image / gss::write_image: PNG, JPEG, EXR, TIFF, ...).
#pragma once
#include "core/image_io.h"
#include "gsscale/errors.h"
