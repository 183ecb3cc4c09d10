#include "train/lpips.h"

#include <string>

#include "gsscale/errors.h"

namespace gss {

namespace {
constexpr int kVector = 16;  // LPIPS_V in lpips.cl: the channels of one float16
// LPIPS_PX x LPIPS_OB in lpips.cl: a work-item's output pixels x float16 channel blocks. 4 x 4 was the
// fastest of the shapes measured on the CPU device (docs/benchmarks.md).
constexpr int kTilePixels = 4, kTileBlocks = 4;
constexpr bool blocks_divide_channels() {
  for (const LpipsConvShape& s : kLpipsConvs)
    if (s.out % (kVector * kTileBlocks) != 0) return false;
  return true;
}
static_assert(blocks_divide_channels(), "every layer's channels must be whole work-item blocks");
}  // namespace

// n feature maps [n][h + 2 pad][w + 2 pad][c], zero border.
struct Lpips::DeviceMap {
  Buffer buffer;
  int n = 0, w = 0, h = 0, c = 0, pad = 0;
};

Lpips::Lpips(Context& ctx, const LpipsWeights& weights) : ctx_(ctx) {
  for (int i = 0; i < 5; ++i) {
    const LpipsConvShape& s = kLpipsConvs[i];
    const size_t taps = size_t(s.kernel) * s.kernel;
    if (weights.kernel[i].size() != taps * s.in * s.out || weights.bias[i].size() != size_t(s.out) ||
        weights.lin[i].size() != size_t(s.out))
      throw Error("Lpips: layer " + std::to_string(i + 1) + "'s weights do not have the network's shapes");
    // HWIO [tap][in][out] -> [out / 16][tap][in][16]: a work-item's weight vectors are contiguous.
    std::vector<float>& k = kernel_[i];
    k.resize(weights.kernel[i].size());
    size_t at = 0;
    for (int ob = 0; ob < s.out / kVector; ++ob)
      for (size_t t = 0; t < taps; ++t)
        for (int c = 0; c < s.in; ++c)
          for (int l = 0; l < kVector; ++l) k[at++] = weights.kernel[i][(t * s.in + c) * s.out + ob * kVector + l];
    bias_[i] = weights.bias[i];
    lin_[i] = weights.lin[i];
  }
}

void Lpips::upload() {
  if (on_device_) return;
  for (int i = 0; i < 5; ++i) {
    d_kernel_[i] = make_buffer(ctx_, "lpips", kernel_[i]);
    d_bias_[i] = make_buffer(ctx_, "lpips", bias_[i]);
    d_lin_[i] = make_buffer(ctx_, "lpips", lin_[i]);
  }
  on_device_ = true;
}

void Lpips::release_device() {
  for (int i = 0; i < 5; ++i) d_kernel_[i] = Buffer(), d_bias_[i] = Buffer(), d_lin_[i] = Buffer();
  on_device_ = false;
}

uint64_t Lpips::weight_bytes() const {
  uint64_t bytes = 0;
  for (int i = 0; i < 5; ++i) bytes += (kernel_[i].size() + bias_[i].size() + lin_[i].size()) * sizeof(float);
  return bytes;
}

Lpips::DeviceMap Lpips::conv_relu(const DeviceMap& in, int layer, int out_pad) {
  const LpipsConvShape& s = kLpipsConvs[layer];
  DeviceMap out;
  out.n = in.n;
  out.c = s.out;
  out.pad = out_pad;
  // `in` carries this convolution's padding as its border.
  out.w = (in.w + 2 * in.pad - s.kernel) / s.stride + 1;
  out.h = (in.h + 2 * in.pad - s.kernel) / s.stride + 1;
  out.buffer =
      Buffer(ctx_, "lpips", size_t(out.n) * (out.h + 2 * out_pad) * (out.w + 2 * out_pad) * out.c * sizeof(float));
  if (out_pad > 0) out.buffer.fill_zero();
  const std::string options = "-DLPIPS_K=" + std::to_string(s.kernel) + " -DLPIPS_STRIDE=" +
                              std::to_string(s.stride) + " -DLPIPS_PX=" + std::to_string(kTilePixels) +
                              " -DLPIPS_OB=" + std::to_string(kTileBlocks);
  cl_kernel k = ctx_.impl().kernel("lpips.cl", "lpips_conv_relu", options);
  set_kernel_args(k, in.buffer.mem(), cl_int(in.w + 2 * in.pad), cl_int(in.h + 2 * in.pad), cl_int(in.c),
                  d_kernel_[layer].mem(), d_bias_[layer].mem(), cl_int(out.w), cl_int(out.h), cl_int(out.c),
                  cl_int(out_pad), out.buffer.mem());
  const size_t tiles = size_t(out.w + kTilePixels - 1) / kTilePixels;
  const size_t global[3] = {tiles * size_t(out.c / (kVector * kTileBlocks)), size_t(out.h), size_t(out.n)};
  enqueue_kernel(ctx_.compute_queue(), k, "lpips_conv_relu", 3, global, nullptr);
  return out;
}

Lpips::DeviceMap Lpips::max_pool(const DeviceMap& in, int out_pad) {
  DeviceMap out;
  out.n = in.n;
  out.c = in.c;
  out.pad = out_pad;
  out.w = (in.w - 3) / 2 + 1;
  out.h = (in.h - 3) / 2 + 1;
  out.buffer =
      Buffer(ctx_, "lpips", size_t(out.n) * (out.h + 2 * out_pad) * (out.w + 2 * out_pad) * out.c * sizeof(float));
  if (out_pad > 0) out.buffer.fill_zero();
  cl_kernel k = ctx_.impl().kernel("lpips.cl", "lpips_max_pool");
  set_kernel_args(k, in.buffer.mem(), cl_int(in.w), cl_int(in.h), cl_int(in.c), cl_int(out.w), cl_int(out.h),
                  cl_int(out_pad), out.buffer.mem());
  const size_t global[3] = {size_t(out.w) * (out.c / kVector), size_t(out.h), size_t(out.n)};
  enqueue_kernel(ctx_.compute_queue(), k, "lpips_max_pool", 3, global, nullptr);
  return out;
}

void Lpips::forward(const std::vector<const std::vector<float>*>& images, int width, int height,
                    const AtRelu& at_relu) {
  if (width < kLpipsMinSide || height < kLpipsMinSide)
    throw InputError("LPIPS needs images of at least " + std::to_string(kLpipsMinSide) + "x" +
                     std::to_string(kLpipsMinSide) + " pixels, got " + std::to_string(width) + "x" +
                     std::to_string(height));
  const size_t values = size_t(width) * height * 3;
  for (const std::vector<float>* image : images)
    if (image->size() != values)
      throw InputError("LPIPS: an image holds " + std::to_string(image->size()) + " floats, not " +
                       std::to_string(width) + "x" + std::to_string(height) + "x3");
  upload();
  const int n = int(images.size());
  DeviceMap x;
  {
    Buffer rgb(ctx_, "lpips", n * values * sizeof(float));
    for (int i = 0; i < n; ++i) rgb.write(images[i]->data(), values * sizeof(float), i * values * sizeof(float));
    x = DeviceMap{Buffer(), n, width, height, 3, kLpipsConvs[0].pad};
    x.buffer = Buffer(ctx_, "lpips", size_t(n) * (height + 2 * x.pad) * (width + 2 * x.pad) * 3 * sizeof(float));
    x.buffer.fill_zero();
    cl_kernel k = ctx_.impl().kernel("lpips.cl", "lpips_scale_input");
    set_kernel_args(k, rgb.mem(), cl_int(width), cl_int(height), cl_int(x.pad), x.buffer.mem());
    const size_t global[3] = {size_t(width), size_t(height), size_t(n)};
    enqueue_kernel(ctx_.compute_queue(), k, "lpips_scale_input", 3, global, nullptr);
  }
  // Each map is released as soon as the next layer has been enqueued from it (OpenCL keeps a released
  // buffer alive for the commands that use it).
  DeviceMap relu = conv_relu(x, 0, 0);
  x = DeviceMap();
  at_relu(0, relu);
  DeviceMap pooled = max_pool(relu, kLpipsConvs[1].pad);
  relu = DeviceMap();
  relu = conv_relu(pooled, 1, 0);
  at_relu(1, relu);
  pooled = max_pool(relu, kLpipsConvs[2].pad);
  relu = DeviceMap();
  relu = conv_relu(pooled, 2, kLpipsConvs[3].pad);
  pooled = DeviceMap();
  at_relu(2, relu);
  relu = conv_relu(relu, 3, kLpipsConvs[4].pad);
  at_relu(3, relu);
  relu = conv_relu(relu, 4, 0);
  at_relu(4, relu);
}

Lpips::Value Lpips::distance(const std::vector<float>& a, const std::vector<float>& b, int width, int height) {
  std::array<Buffer, 5> row_sums;
  std::array<int, 5> rows{}, cols{};
  forward({&a, &b}, width, height, [&](int layer, const DeviceMap& f) {
    Buffer dist(ctx_, "lpips", size_t(f.w) * f.h * sizeof(float));
    cl_kernel kd = ctx_.impl().kernel("lpips.cl", "lpips_distance");
    set_kernel_args(kd, f.buffer.mem(), cl_int(f.w), cl_int(f.h), cl_int(f.c), cl_int(f.pad), d_lin_[layer].mem(),
                    dist.mem());
    const size_t global[2] = {size_t(f.w), size_t(f.h)};
    enqueue_kernel(ctx_.compute_queue(), kd, "lpips_distance", 2, global, nullptr);
    row_sums[layer] = Buffer(ctx_, "lpips", size_t(f.h) * sizeof(float));
    cl_kernel kr = ctx_.impl().kernel("lpips.cl", "lpips_row_sums");
    set_kernel_args(kr, dist.mem(), cl_int(f.w), cl_int(f.h), row_sums[layer].mem());
    const size_t global_rows = size_t(f.h);
    enqueue_kernel(ctx_.compute_queue(), kr, "lpips_row_sums", 1, &global_rows, nullptr);
    rows[layer] = f.h;
    cols[layer] = f.w;
  });
  Value v;
  for (int l = 0; l < 5; ++l) {  // blocking reads after every kernel above; rows, then layers, in order
    const std::vector<float> sums = row_sums[l].download<float>(size_t(rows[l]));
    double s = 0;
    for (float r : sums) s += r;
    v.layers[l] = s / (double(rows[l]) * cols[l]);
    v.total += v.layers[l];
  }
  return v;
}

std::array<Lpips::FeatureMap, 5> Lpips::features(const std::vector<float>& image, int width, int height) {
  std::array<FeatureMap, 5> out;
  forward({&image}, width, height, [&](int layer, const DeviceMap& f) {
    const int row = f.w + 2 * f.pad;
    const std::vector<float> all = f.buffer.download<float>(size_t(f.h + 2 * f.pad) * row * f.c);
    FeatureMap& m = out[layer];
    m.width = f.w;
    m.height = f.h;
    m.channels = f.c;
    m.values.resize(size_t(f.w) * f.h * f.c);
    for (int y = 0; y < f.h; ++y)  // without the border
      std::copy_n(all.begin() + (size_t(y + f.pad) * row + f.pad) * f.c, size_t(f.w) * f.c,
                  m.values.begin() + size_t(y) * f.w * f.c);
  });
  return out;
}

}  // namespace gss
