#include "reference/lpips_ref.h"

#include <algorithm>
#include <cmath>

namespace gss::ref {
namespace {

FeatureMap conv_relu(const FeatureMap& in, const LpipsLayer& l, const std::vector<double>& kernel,
                     const std::vector<double>& bias) {
  FeatureMap out;
  out.width = (in.width + 2 * l.pad - l.kernel) / l.stride + 1;
  out.height = (in.height + 2 * l.pad - l.kernel) / l.stride + 1;
  out.channels = l.out;
  out.values.assign(size_t(out.width) * out.height * l.out, 0.0);
  for (int oy = 0; oy < out.height; ++oy)
    for (int ox = 0; ox < out.width; ++ox)
      for (int o = 0; o < l.out; ++o) {
        double s = bias[o];
        for (int ky = 0; ky < l.kernel; ++ky)
          for (int kx = 0; kx < l.kernel; ++kx) {
            const int iy = oy * l.stride - l.pad + ky, ix = ox * l.stride - l.pad + kx;
            if (iy < 0 || iy >= in.height || ix < 0 || ix >= in.width) continue;  // zero padding
            for (int c = 0; c < l.in; ++c)
              s += in.values[(size_t(iy) * in.width + ix) * l.in + c] *
                   kernel[((size_t(ky) * l.kernel + kx) * l.in + c) * l.out + o];
          }
        out.values[(size_t(oy) * out.width + ox) * l.out + o] = std::max(s, 0.0);
      }
  return out;
}

FeatureMap max_pool(const FeatureMap& in) {  // 3x3, stride 2, no padding
  FeatureMap out;
  out.width = (in.width - 3) / 2 + 1;
  out.height = (in.height - 3) / 2 + 1;
  out.channels = in.channels;
  out.values.resize(size_t(out.width) * out.height * in.channels);
  for (int oy = 0; oy < out.height; ++oy)
    for (int ox = 0; ox < out.width; ++ox)
      for (int c = 0; c < in.channels; ++c) {
        double m = -INFINITY;
        for (int dy = 0; dy < 3; ++dy)
          for (int dx = 0; dx < 3; ++dx)
            m = std::max(m, in.values[(size_t(2 * oy + dy) * in.width + 2 * ox + dx) * in.channels + c]);
        out.values[(size_t(oy) * out.width + ox) * in.channels + c] = m;
      }
  return out;
}

}  // namespace

std::array<FeatureMap, 5> lpips_features(const LpipsNet& net, const std::vector<double>& image, int width, int height) {
  const double shift[3] = {-0.030, -0.088, -0.188}, scale[3] = {0.458, 0.448, 0.450};
  FeatureMap x{width, height, 3, std::vector<double>(image.size())};
  for (size_t i = 0; i < image.size(); ++i) x.values[i] = (2 * image[i] - 1 - shift[i % 3]) / scale[i % 3];
  std::array<FeatureMap, 5> relu;
  for (int l = 0; l < 5; ++l) {
    if (l == 1 || l == 2) x = max_pool(x);
    relu[l] = conv_relu(x, kAlexNet[l], net.kernel[l], net.bias[l]);
    x = relu[l];
  }
  return relu;
}

LpipsValue lpips(const LpipsNet& net, const std::vector<double>& a, const std::vector<double>& b, int width,
                 int height) {
  const std::array<FeatureMap, 5> fa = lpips_features(net, a, width, height),
                                  fb = lpips_features(net, b, width, height);
  LpipsValue v;
  for (int l = 0; l < 5; ++l) {
    const int c = fa[l].channels;
    const size_t pixels = size_t(fa[l].width) * fa[l].height;
    double sum = 0;
    for (size_t p = 0; p < pixels; ++p) {
      const double* x = &fa[l].values[p * c];
      const double* y = &fb[l].values[p * c];
      double nx = 0, ny = 0;
      for (int k = 0; k < c; ++k) nx += x[k] * x[k], ny += y[k] * y[k];
      nx = std::sqrt(nx) + 1e-10;
      ny = std::sqrt(ny) + 1e-10;
      for (int k = 0; k < c; ++k) {
        const double d = x[k] / nx - y[k] / ny;
        sum += net.lin[l][k] * d * d;
      }
    }
    v.layers[l] = sum / double(pixels);
    v.total += v.layers[l];
  }
  return v;
}

}  // namespace gss::ref
