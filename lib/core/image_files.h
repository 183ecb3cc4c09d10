// Which file names are images: the extensions the capture readers treat as image files.
#pragma once
#include <string>

namespace gss {

// True for .png .jpg .jpeg .exr .tif .tiff .bmp .webp .hdr .tga .jp2 .pfm .ppm .pgm, in any case.
bool has_image_extension(const std::string& path);

}  // namespace gss
