// gss::Image: a host image [H, W, C] of floats, and image files through OpenImageIO (gss::read_image /
// gss::write_image: PNG, JPEG, EXR, TIFF, ...): float pixels in, 8-bit (or whatever the extension implies) out.
#pragma once
#include <string>
#include <vector>

#include "gsscale/export.h"

namespace gss {

struct Image {
  int width = 0, height = 0, channels = 0;
  std::vector<float> pixels;  // [H, W, C] linear 0..1, as stored in the file (no colour conversion)
};

// Reads any format OIIO knows, converted to float. Throws gss::InputError naming the file.
GSS_API Image read_image(const std::string& path);

// Writes by extension (PNG is 8-bit). Values are clamped to [0, 1] and rounded for integer formats.
// Writes "<dir>/.<name>.tmp.<ext>" first and renames it into place, so readers never see half a file.
// Throws gss::Error naming the path on failure.
GSS_API void write_image(const std::string& path, const Image& image);

}  // namespace gss
