// The evaluation loop shared by gss::Trainer (which renders its own way: resident, or offloaded from the
// visible rows) and gss::evaluate_model (a host model uploaded whole).
#pragma once
#include <functional>
#include <vector>

#include "gsscale/evaluate.h"
#include "gsscale/render.h"

namespace gss {

// The render of a view [H, W, 3] with the given settings.
using RenderView = std::function<std::vector<float>(const Camera&, const RenderSettings&)>;

// PSNR/SSIM and LPIPS over the dataset's test views (renders clamped to [0, 1], as gsplat evaluates); step
// and gaussians are left 0 for the caller. The LPIPS weights go to the device once for all views
// (once per view under a device budget).
EvalResult evaluate_test_views(Context& ctx, const Dataset& dataset, const RenderView& render_view,
                               const EvalOptions& options);

}  // namespace gss
