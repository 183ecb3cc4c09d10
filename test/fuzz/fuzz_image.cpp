// Fuzz target: the training decode of one image (core/image_decode.h), as Dataset::open runs it: the header
// size, the decode with alpha composited and kept as a mask (a JPEG walked for completeness first), and the
// area resize to half size. A file starting with JPEG's start-of-image marker is named .jpg, any other .png.
#include <algorithm>
#include <cstddef>
#include <cstdint>

#include "core/image_decode.h"
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const bool jpeg = size >= 2 && data[0] == 0xFF && data[1] == 0xD8;
  const std::string path = gss::fuzz::write_scratch(jpeg ? "input.jpg" : "input.png", data, size);
  gss::fuzz::expect_only_gss_errors([&] {
    // Plain ints, not a structured binding: C++17 lambdas (clang) cannot capture those.
    const std::pair<int, int> header = gss::image_file_size(path);
    const int w = header.first, h = header.second;
    if (w <= 0 || h <= 0) gss::fuzz::finding("a header size that is not positive");
    // Dataset::open compares the header with the camera before decoding; a huge header is not decoded here.
    if (static_cast<uint64_t>(w) * static_cast<uint64_t>(h) > (1u << 20)) return;
    for (const bool mask : {false, true}) {
      gss::fuzz::expect_only_gss_errors([&] {
        const gss::Image im = gss::decode_training_image(path, gss::AlphaHandling{mask, {0.25f, 0.5f, 0.75f}});
        if (im.width != w || im.height != h) gss::fuzz::finding("decoded size differs from the header's");
        if (im.channels != (mask ? 4 : 3) || im.pixels.size() != static_cast<size_t>(w) * h * im.channels)
          gss::fuzz::finding("decoded channels or pixel count");
        // 8- and 16-bit formats: every value, composited or straight, stays in 0..1.
        for (const float v : im.pixels)
          if (!(v >= 0.0f && v <= 1.0f)) gss::fuzz::finding("a decoded value outside 0..1");
        const gss::Image half = gss::resize_area(im, std::max(1, w / 2), std::max(1, h / 2));
        if (half.pixels.size() != static_cast<size_t>(half.width) * half.height * im.channels)
          gss::fuzz::finding("resized pixel count");
      });
    }
  });
  return 0;
}
