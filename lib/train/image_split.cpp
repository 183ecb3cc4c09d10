#include "train/image_split.h"

#include <algorithm>
#include <cstdlib>
#include <string>

#include "render/bin.h"
#include "gsscale/ledger.h"

namespace gss {
namespace {

static_assert(kTileSize >= kLossHalo, "a halo of one tile must cover the loss's reach");

// For each row of `part` (ascending ids), its row in `whole` (ascending ids, a superset).
std::vector<uint32_t> rows_in(const std::vector<uint32_t>& whole, const std::vector<uint32_t>& part) {
  std::vector<uint32_t> rows(part.size());
  size_t i = 0;
  for (size_t j = 0; j < part.size(); ++j) {
    while (i < whole.size() && whole[i] < part[j]) ++i;
    if (i == whole.size() || whole[i] != part[j])
      throw Error("image split: Gaussian " + std::to_string(part[j]) + " is visible in a part but not in the view");
    rows[j] = uint32_t(i);
  }
  return rows;
}

std::vector<float> crop(const std::vector<float>& pixels, int width, const PixelRect& r) {
  std::vector<float> out(size_t(r.width()) * r.height() * 3);
  for (int y = 0; y < r.height(); ++y)
    std::copy_n(pixels.begin() + (size_t(r.y0 + y) * width + r.x0) * 3, size_t(r.width()) * 3,
                out.begin() + size_t(y) * r.width() * 3);
  return out;
}

// Copies the region `r` (in `window`'s frame at offset (ox, oy)) of a window render into the view image.
void paste(std::vector<float>& view, int view_width, const std::vector<float>& window_pixels, int window_width,
           const PixelRect& r, int ox, int oy) {
  for (int y = r.y0; y < r.y1; ++y)
    std::copy_n(window_pixels.begin() + (size_t(y - oy) * window_width + (r.x0 - ox)) * 3, size_t(r.width()) * 3,
                view.begin() + (size_t(y) * view_width + r.x0) * 3);
}

// Replaces regions[i] by its two balanced halves (first at i); false when it is one tile across.
bool split_region(Context& ctx, const GaussianBuffers& geometry, const Camera& cam, const ProjectParams& params,
                  std::vector<PixelRect>& regions, size_t i) {
  PixelRect a, b;
  if (!split_balanced(ctx, geometry, cam, params, regions[i], a, b)) return false;
  regions[i] = b;
  regions.insert(regions.begin() + std::ptrdiff_t(i), a);
  return true;
}

// A part's visible set: from the index when the inputs have one (the same set as cull_visible).
VisibleSet cull_part(Context& ctx, const ViewInputs& in, const GaussianBuffers& geometry, const Camera& cam,
                     const ProjectParams& params, const PixelRect& window) {
  return in.cull ? in.cull->cull(ctx, geometry, cam, params, window) : cull_visible(ctx, geometry, cam, params, window);
}

// The SH gradients' host vector, [count]: the caller's storage when given (its capacity kept).
std::vector<float> sh_grad_storage(const ViewInputs& in, size_t count) {
  std::vector<float> v = in.v_sh_storage ? std::move(*in.v_sh_storage) : std::vector<float>();
  v.resize(count);
  return v;
}

}  // namespace

PixelRect with_halo(const PixelRect& r, const Camera& cam) {
  return {std::max(r.x0 - kTileSize, 0), std::max(r.y0 - kTileSize, 0), std::min(r.x1 + kTileSize, cam.width),
          std::min(r.y1 + kTileSize, cam.height)};
}

bool split_balanced(Context& ctx, const GaussianBuffers& geometry, const Camera& cam, const ProjectParams& params,
                    const PixelRect& region, PixelRect& first, PixelRect& second) {
  const bool columns = region.width() >= region.height();
  const int lo_px = columns ? region.x0 : region.y0, hi_px = columns ? region.x1 : region.y1;
  const int lines = (hi_px - lo_px + kTileSize - 1) / kTileSize;  // tiles across; cut after tile 1..lines-1
  if (lines < 2) return false;
  // For every cut k at once (one projection, cl/image_split.cl split_counts): how many Gaussians the first
  // half's window sees from cut k on, and the second half's up to cut k.
  const PixelRect outer = with_halo(region, cam);
  check_window(outer, cam);
  std::vector<uint32_t> first_cut(size_t(lines), 0), last_cut(size_t(lines), 0);
  if (geometry.n > 0) {
    Buffer first_buffer = make_buffer(ctx, "split counts", first_cut);
    Buffer last_buffer = make_buffer(ctx, "split counts", last_cut);
    cl_kernel k = ctx.impl().kernel("image_split.cl", "split_counts");
    set_kernel_args(k, geometry.means->mem(), geometry.quats->mem(), geometry.log_scales->mem(), cl_uint(geometry.n),
                    viewmat_arg(cam), intrinsics_arg(cam), cl_int(cam.width), cl_int(cam.height), params.eps2d,
                    params.near_plane, params.far_plane, rect_arg(outer), cl_int(columns ? 0 : 1), cl_int(lo_px),
                    cl_int(kTileSize), cl_int(lines), first_buffer.mem(), last_buffer.mem());
    const size_t global = geometry.n;
    enqueue_kernel(ctx.compute_queue(), k, "split_counts", 1, &global, nullptr);
    first_cut = first_buffer.download<uint32_t>(size_t(lines));
    last_cut = last_buffer.download<uint32_t>(size_t(lines));
  }
  // imbalance[k]: the first half's count minus the second's at cut k (prefix minus suffix sums).
  std::vector<int64_t> imbalance(size_t(lines), 0);
  int64_t seen_first = 0, seen_second = 0;
  for (int k = 1; k < lines; ++k) imbalance[size_t(k)] = (seen_first += first_cut[size_t(k)]);
  for (int k = lines - 1; k >= 1; --k) imbalance[size_t(k)] -= (seen_second += last_cut[size_t(k)]);
  // The first half's count grows with the cut and the second's shrinks: take the first cut where the first
  // half sees at least as many as the second (the last cut if none), or the one before if more even.
  int cut = 1;
  while (cut < lines - 1 && imbalance[size_t(cut)] < 0) ++cut;
  if (cut > 1 && std::llabs(imbalance[size_t(cut - 1)]) < std::llabs(imbalance[size_t(cut)])) --cut;
  const int cut_px = lo_px + cut * kTileSize;
  first = region;
  second = region;
  (columns ? first.x1 : first.y1) = cut_px;
  (columns ? second.x0 : second.y0) = cut_px;
  return true;
}

SceneBuffers visible_subset(Context& ctx, const ViewInputs& in, const VisibleSet& set,
                           const std::vector<uint32_t>* rows) {
  const size_t K3 = 3 * size_t(sh_coeff_count(in.sh_degree));
  SceneBuffers s;
  s.n = set.count;
  s.sh_degree = in.sh_degree;
  s.means = gather_rows(ctx, in.geometry->means, set, 3, "visible geometry");
  s.quats = gather_rows(ctx, in.geometry->quats, set, 4, "visible geometry");
  s.log_scales = gather_rows(ctx, in.geometry->log_scales, set, 3, "visible geometry");
  if (set.count > 0 && set.projected.bytes() == size_t(set.count) * 8 * sizeof(float)) s.projected = &set.projected;
  if (!rows && in.device_opacity && in.device_sh) {
    s.opacity_logits = std::move(*in.device_opacity);
    s.sh_coeffs = std::move(*in.device_sh);
    return s;
  }
  if (!rows) {
    s.opacity_logits = make_buffer(ctx, "visible appearance", *in.opacity);
    s.sh_coeffs = make_buffer(ctx, "visible appearance", *in.sh);
    return s;
  }
  std::vector<float> opacity(rows->size()), sh(rows->size() * K3);
  for (size_t j = 0; j < rows->size(); ++j) {
    opacity[j] = (*in.opacity)[(*rows)[j]];
    std::copy_n(in.sh->begin() + (*rows)[j] * K3, K3, sh.begin() + j * K3);
  }
  s.opacity_logits = make_buffer(ctx, "visible appearance", opacity);
  s.sh_coeffs = make_buffer(ctx, "visible appearance", sh);
  return s;
}

std::vector<float> render_view(Context& ctx, const ViewInputs& in, const Camera& cam, const RenderSettings& settings) {
  const GaussianBuffers geometry = in.geometry->geometry();
  std::vector<PixelRect> regions = {whole_view(cam)};
  try {
    return download_render(render_forward(ctx, visible_subset(ctx, in, *in.visible, nullptr), cam, settings));
  } catch (const OutOfDeviceMemory&) {
    // Refused whole: two halves, each split again while refused.
    if (!split_region(ctx, geometry, cam, settings.projection, regions, 0)) throw;
  }
  std::vector<float> out(size_t(cam.width) * cam.height * 3, 0.f);
  for (size_t i = 0; i < regions.size();) {
    const PixelRect region = regions[i];
    try {
      const VisibleSet part = cull_part(ctx, in, geometry, cam, settings.projection, region);
      const std::vector<uint32_t> rows = rows_in(in.visible->host, part.host);
      RenderSettings part_settings = settings;
      part_settings.window = region;  // no loss here, so no halo
      const Frame frame = render_forward(ctx, visible_subset(ctx, in, part, &rows), cam, part_settings);
      paste(out, cam.width, download_render(frame), region.width(), region, region.x0, region.y0);
      ++i;
    } catch (const OutOfDeviceMemory&) {
      if (!split_region(ctx, geometry, cam, settings.projection, regions, i)) throw;
    }
  }
  return out;
}

ViewGrads view_gradients(Context& ctx, const ViewInputs& in, const Camera& cam, const RenderSettings& settings,
                         const Image& target, float ssim_lambda, std::vector<PixelRect> regions,
                         StageTimer* timer) {
  const VisibleSet& visible = *in.visible;
  const uint32_t m = visible.count;
  const size_t K3 = 3 * size_t(sh_coeff_count(in.sh_degree));
  const GaussianBuffers geometry = in.geometry->geometry();
  ViewGrads out;


  // The unsplit step: the whole view at once. A budget refusal falls through to two parts.
  if (regions.size() == 1 && regions[0].empty()) {
    try {
      const SceneBuffers subset = visible_subset(ctx, in, visible, nullptr);
      stage_stop(timer, ctx, "gather");
      Frame frame = render_forward(ctx, subset, cam, settings);
      stage_stop(timer, ctx, "render");
      const Buffer target_buffer = make_buffer(ctx, "target image", target.pixels);
      LossResult loss = image_loss(ctx, frame.image.render, target_buffer, cam.width, cam.height, ssim_lambda);
      stage_stop(timer, ctx, "loss");
      // Where the device shares host memory, sh_bwd writes the SH gradients into their host vector: no copy.
      const bool zero_copy = ctx.impl().zero_copy;
      out.v_sh = sh_grad_storage(in, m * K3);
      SceneGrads grads = render_backward(ctx, subset, frame, loss.v_render, nullptr, nullptr, nullptr,
                                         zero_copy ? out.v_sh.data() : nullptr);
      stage_stop(timer, ctx, "backward");
      loss.v_render = Buffer();
      out.loss = std::move(loss);
      out.v_means = std::move(grads.geometry.v_means);
      out.v_quats = std::move(grads.geometry.v_quats);
      out.v_log_scales = std::move(grads.geometry.v_log_scales);
      out.v_means2d = std::move(grads.raster.v_means2d);
      out.v_opacity = grads.geometry.v_opacity_logits.download<float>(m);
      if (zero_copy)
        grads.v_sh_coeffs.sync_host();
      else
        grads.v_sh_coeffs.read(out.v_sh.data(), out.v_sh.size() * sizeof(float));
      out.render = download_render(frame);
      out.radii = std::move(frame.projection.radii);
      stage_stop(timer, ctx, "download");
      out.regions = regions;
      return out;
    } catch (const OutOfDeviceMemory&) {
      regions = {whole_view(cam)};
      if (!split_region(ctx, geometry, cam, settings.projection, regions, 0)) throw;
    }
  }

  // In parts: each region is rendered with its halo, and its gradients are added to the view's rows.
  out.v_means = Buffer(ctx, "split gradients", size_t(m) * 3 * sizeof(float));
  out.v_quats = Buffer(ctx, "split gradients", size_t(m) * 4 * sizeof(float));
  out.v_log_scales = Buffer(ctx, "split gradients", size_t(m) * 3 * sizeof(float));
  out.v_means2d = Buffer(ctx, "split gradients", size_t(m) * 2 * sizeof(float));
  for (Buffer* b : {&out.v_means, &out.v_quats, &out.v_log_scales, &out.v_means2d}) b->fill_zero();
  out.radii = make_buffer(ctx, "split gradients", std::vector<int32_t>(size_t(m) * 2, 1));  // all rows seen
  out.v_opacity.assign(m, 0.f);
  out.v_sh = sh_grad_storage(in, m * K3);
  std::fill(out.v_sh.begin(), out.v_sh.end(), 0.f);
  out.render.assign(size_t(cam.width) * cam.height * 3, 0.f);
  const double view_pixels = double(cam.width) * cam.height;

  for (size_t i = 0; i < regions.size();) {
    const PixelRect region = regions[i];
    const PixelRect window = with_halo(region, cam);
    try {
      const VisibleSet part = cull_part(ctx, in, geometry, cam, settings.projection, window);
      const std::vector<uint32_t> rows = rows_in(visible.host, part.host);
      const SceneBuffers subset = visible_subset(ctx, in, part, &rows);
      RenderSettings part_settings = settings;
      part_settings.window = window;
      const Frame frame = render_forward(ctx, subset, cam, part_settings);
      const Buffer target_buffer = make_buffer(ctx, "target image", crop(target.pixels, cam.width, window));
      const LossRegion loss_region{region.x0 - window.x0, region.y0 - window.y0, region.x1 - window.x0,
                                   region.y1 - window.y0, view_pixels};
      const LossResult loss = image_loss(ctx, frame.image.render, target_buffer, window.width(), window.height(),
                                         ssim_lambda, true, &loss_region);
      const SceneGrads grads = render_backward(ctx, subset, frame, loss.v_render);
      const Buffer row_buffer = make_buffer(ctx, "split gradients", rows);
      // Nothing below allocates device memory: a refusal above leaves the sums untouched.
      scatter_add_rows(ctx, grads.geometry.v_means, row_buffer, part.count, 3, out.v_means);
      scatter_add_rows(ctx, grads.geometry.v_quats, row_buffer, part.count, 4, out.v_quats);
      scatter_add_rows(ctx, grads.geometry.v_log_scales, row_buffer, part.count, 3, out.v_log_scales);
      scatter_add_rows(ctx, grads.raster.v_means2d, row_buffer, part.count, 2, out.v_means2d);
      const std::vector<float> v_opacity = grads.geometry.v_opacity_logits.download<float>(part.count);
      const std::vector<float> v_sh = grads.v_sh_coeffs.download<float>(part.count * K3);
      for (size_t j = 0; j < rows.size(); ++j) {
        out.v_opacity[rows[j]] += v_opacity[j];
        float* dst = out.v_sh.data() + rows[j] * K3;
        for (size_t c = 0; c < K3; ++c) dst[c] += v_sh[j * K3 + c];
      }
      paste(out.render, cam.width, download_render(frame), window.width(), region, window.x0, window.y0);
      out.loss.loss += loss.loss;
      out.loss.l1 += loss.l1;
      out.loss.ssim += loss.ssim;
      stage_stop(timer, ctx, "part");
      ++i;
    } catch (const OutOfDeviceMemory&) {
      if (!split_region(ctx, geometry, cam, settings.projection, regions, i)) throw;
    }
  }
  out.regions = std::move(regions);
  return out;
}

}  // namespace gss
