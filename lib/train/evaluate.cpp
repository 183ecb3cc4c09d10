#include "train/evaluate.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <optional>

#include "core/composite.h"
#include "gsscale/errors.h"
#include "gsscale/image.h"
#include "gsscale/trainer.h"
#include "render/renderer.h"
#include "train/loss.h"
#include "train/lpips.h"

namespace fs = std::filesystem;

namespace gss {
namespace {

// Side by side: ground truth | render | absolute error (x4, so small errors are visible).
void write_comparison(const std::string& dir, const Dataset::View& view, const Image& truth,
                      const std::vector<float>& render) {
  const int w = view.camera.width, h = view.camera.height;
  Image out;
  out.width = 3 * w;
  out.height = h;
  out.channels = 3;
  out.pixels.assign(size_t(out.width) * h * 3, 0.f);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) {
        const size_t src = (size_t(y) * w + x) * 3 + c;
        const float t = truth.pixels[src], r = render[src];
        out.pixels[(size_t(y) * out.width + x) * 3 + c] = t;
        out.pixels[(size_t(y) * out.width + w + x) * 3 + c] = r;
        out.pixels[(size_t(y) * out.width + 2 * w + x) * 3 + c] = std::min(1.f, 4.f * std::abs(t - r));
      }
  const fs::path path = fs::path(dir) / (fs::path(view.name).stem().string() + ".png");
  fs::create_directories(path.parent_path());
  write_image(path.string(), out);
}

// The evaluation's LPIPS network, or nothing and the reason in `note`.
std::optional<Lpips> open_lpips(Context& ctx, const EvalOptions& options, std::string& note) {
  if (!options.lpips) {
    note = "LPIPS turned off";
    return std::nullopt;
  }
  const std::string path = options.lpips_weights.empty() ? lpips_weights_path() : options.lpips_weights;
  std::error_code ec;
  if (path.empty())
    note = "no LPIPS weights: GSS_LPIPS_WEIGHTS, XDG_CACHE_HOME and HOME are all unset";
  else if (!fs::exists(path, ec))
    note = "no LPIPS weights at " + path + " (scripts/setup.sh fetches and converts them)";
  else
    try {
      return Lpips(ctx, read_lpips_weights(path));
    } catch (const InputError& e) {  // names the file and what is wrong with it
      note = e.what();
    }
  return std::nullopt;
}

}  // namespace

EvalResult evaluate_test_views(Context& ctx, const Dataset& dataset, const RenderView& render_view,
                               const EvalOptions& options) {
  EvalResult r;
  const std::vector<size_t>& test = dataset.test_views();
  std::string lpips_note;
  std::optional<Lpips> lpips = test.empty() ? std::nullopt : open_lpips(ctx, options, lpips_note);
  if (test.empty()) lpips_note = "no test views";
  for (size_t i : test) {
    const Dataset::View& view = dataset.view(i);
    RenderSettings settings;
    settings.background = options.background;
    settings.sh_degree = options.sh_degree;
    std::vector<float> render = render_view(view.camera, settings);
    for (float& v : render) v = std::clamp(v, 0.f, 1.f);
    // A dataset that keeps the alpha (trained over random backgrounds) is scored over the evaluation's.
    const Image target = composite_over(dataset.image(i), options.background);
    ViewMetrics m{view.name, psnr(render, target.pixels),
                  ssim(ctx, render, target.pixels, view.camera.width, view.camera.height)};
    const int w = view.camera.width, h = view.camera.height;
    if (lpips && (w < kLpipsMinSide || h < kLpipsMinSide)) {
      lpips_note = "test view " + view.name + " is " + std::to_string(w) + "x" + std::to_string(h) +
                   ", under LPIPS's " + std::to_string(kLpipsMinSide) + "x" + std::to_string(kLpipsMinSide);
      lpips.reset();
    }
    if (lpips) {
      try {
        m.lpips = lpips->distance(render, target.pixels, w, h).total;
        // Under a budget the next render gets the memory it would have without LPIPS.
        if (ctx.ledger().device_budget() != 0) lpips->release_device();
      } catch (const OutOfDeviceMemory& e) {
        lpips_note = std::string("the device budget leaves no room for LPIPS: ") + e.what();
        lpips.reset();
      }
    }
    if (!options.comparison_dir.empty()) write_comparison(options.comparison_dir, view, target, render);
    r.psnr += m.psnr;
    r.ssim += m.ssim;
    r.views.push_back(m);
  }
  if (!test.empty()) {
    r.psnr /= double(test.size());
    r.ssim /= double(test.size());
  }
  if (lpips) {  // every view has its value: the mean in view order
    r.lpips = 0;
    for (const ViewMetrics& v : r.views) r.lpips += v.lpips;
    r.lpips /= double(r.views.size());
  } else {  // none, or some views only: no value at all
    for (ViewMetrics& v : r.views) v.lpips = std::numeric_limits<double>::quiet_NaN();
    r.lpips_note = lpips_note;
  }
  return r;
}

EvalResult evaluate_model(Context& ctx, const Dataset& dataset, const GaussianSet& model, const EvalOptions& options) {
  const SceneBuffers scene = upload_scene_buffers(ctx, model);
  EvalResult r = evaluate_test_views(ctx, dataset, [&](const Camera& cam, const RenderSettings& s) {
    return download_render(render_forward(ctx, scene, cam, s));
  }, options);
  r.gaussians = scene.n;
  return r;
}

void write_metrics(const std::string& path, const Context& ctx, const EvalResult& r, double wall_seconds) {
  // null, not NaN (which JSON cannot hold), where LPIPS was not computed.
  const auto lpips = [](double v) { return std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v); };
  nlohmann::json j = {{"psnr", r.psnr},
                      {"ssim", r.ssim},
                      {"lpips", lpips(r.lpips)},
                      {"num_gaussians", r.gaussians},
                      {"steps", r.step},
                      {"wall_s", wall_seconds},
                      {"peak_device_bytes", ctx.ledger().peak(Residency::device)},
                      {"peak_mapped_host_bytes", ctx.ledger().peak(Residency::mapped_host)},
                      {"test_views", r.views.size()},
                      {"per_image", nlohmann::json::array()}};
  if (std::isnan(r.lpips)) j["lpips_note"] = r.lpips_note;
  // The worst view: a floater in front of one camera hides in the mean, not here.
  if (!r.views.empty()) {
    const ViewMetrics& w = *std::min_element(r.views.begin(), r.views.end(),
                                             [](const ViewMetrics& a, const ViewMetrics& b) { return a.psnr < b.psnr; });
    j["worst_view"] = {{"name", w.name}, {"psnr", w.psnr}, {"ssim", w.ssim}, {"lpips", lpips(w.lpips)}};
  }
  for (const ViewMetrics& v : r.views)
    j["per_image"].push_back({{"name", v.name}, {"psnr", v.psnr}, {"ssim", v.ssim}, {"lpips", lpips(v.lpips)}});
  // Each owner's own peak (they need not coincide with the total's peak).
  j["peak_device_bytes_by_owner"] = nlohmann::json::object();
  for (const Ledger::Holder& h : ctx.ledger().peak_holders(Residency::device))
    j["peak_device_bytes_by_owner"][h.owner] = h.bytes;
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    out << j.dump(2) << "\n";
    out.close();
    if (!out) {
      const int err = errno;  // the failed write's reason (ENOSPC, EFBIG, ...)
      std::error_code ec;
      fs::remove(tmp, ec);
      throw Error("cannot write " + tmp + ": " + std::strerror(err));
    }
  }
  fs::rename(tmp, path);
}

}  // namespace gss
