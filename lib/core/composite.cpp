#include "core/composite.h"

#include "gsscale/errors.h"

namespace gss {

Image composite_over(const Image& image, const std::array<float, 3>& background) {
  if (image.channels == 3) return image;
  if (image.channels != 4) throw Error("composite_over: expected 3 or 4 channels, got " + std::to_string(image.channels));
  Image out;
  out.width = image.width;
  out.height = image.height;
  out.channels = 3;
  const size_t n = size_t(image.width) * size_t(image.height);
  out.pixels.resize(n * 3);
  for (size_t i = 0; i < n; ++i) {
    const float* src = &image.pixels[i * 4];
    const float a = src[3];
    for (int k = 0; k < 3; ++k) {
      const float premul = src[k] * a;
      out.pixels[i * 3 + size_t(k)] = premul + background[size_t(k)] * (1.0f - a);
    }
  }
  return out;
}

}  // namespace gss
