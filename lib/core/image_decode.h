// Decoding a capture's images for training, beside image I/O (gsscale/image.h: read_image, write_image):
// the header-only size, the JPEG completeness check, the decode to RGB (alpha composited) or RGBA (alpha
// as a mask), and the area resize used for reduced copies. No OpenCL: testable and fuzzable on its own.
#pragma once
#include <array>
#include <string>
#include <utility>

#include "gsscale/image.h"

namespace gss {

// Width and height from an image's header only (no pixel decode). Throws gss::InputError naming the file.
std::pair<int, int> image_file_size(const std::string& path);

// libjpeg decodes a truncated file without an error (the missing rows come out grey), so a JPEG is
// walked marker by marker: header segments by their lengths, entropy-coded data up to the next marker,
// until the EOI marker. Data after EOI (e.g. an appended video) is allowed. Throws gss::InputError.
void check_jpeg_complete(const std::string& path);

// libpng allocates each chunk's claimed length before it reads it, so a 1 KB file whose text chunk says
// 1 GiB costs 1 GiB. A PNG (by its signature; other files pass) is walked chunk by chunk first: every
// length must fit in the bytes left. Throws gss::InputError naming the file, the chunk and its offset.
void check_png_chunks(const std::string& path);
// The same for a JPEG's header segments (by its start-of-image marker): each length fits in the file, and
// a Photoshop APP13 segment's IPTC block fits in its segment (OpenImageIO 2.4 trusts the block's own size
// and reads past the segment). Throws gss::InputError naming the file and the byte offset.
void check_jpeg_headers(const std::string& path);
// Both, run before OpenImageIO opens a file (read_image, image_file_size, decode_training_image).
void check_image_headers(const std::string& path);

// True for a .jpg / .jpeg name (either case), the files check_jpeg_complete is run on before a resize.
bool has_jpeg_extension(const std::string& path);

// How decode_training_image treats alpha (DatasetOptions::alpha "composite" / "mask").
struct AlphaHandling {
  bool mask = false;                         // true: RGBA [H, W, 4] with straight colour and alpha
  std::array<float, 3> background{0, 0, 0};  // false: RGB [H, W, 3] composited over this colour
};

// Decodes `path` to float RGB [H, W, 3] (composite) or RGBA [H, W, 4] (mask): grey replicated, colour
// straight where the format stores it so, a missing alpha taken as 1. Throws gss::InputError naming the file.
Image decode_training_image(const std::string& path, const AlphaHandling& alpha);

// Area-average resampling of [H, W, C] to [out_h, out_w, C]: each output pixel is the mean of the source
// area it covers (fractional edges weighted), so an integer factor is an exact N×N box filter.
Image resize_area(const Image& src, int out_w, int out_h);

}  // namespace gss
