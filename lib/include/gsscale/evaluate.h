// Scoring a model on a capture's test views the way gsscale-train does, for models trained anywhere
// (any Inria-layout PLY through gss::read_ply): each test view is rendered over `background`, clamped to
// [0, 1], and compared with its image by PSNR and SSIM (11x11 Gaussian window, sigma 1.5).
//
//   const gss::Dataset data = gss::Dataset::open("capture", gss::DatasetOptions{});
//   const gss::EvalResult r = gss::evaluate_model(ctx, data, gss::read_ply("model.ply"));
//   gss::write_metrics("metrics.json", ctx, r, 0.0);
#pragma once
#include <array>
#include <string>

#include "gsscale/context.h"
#include "gsscale/dataset.h"
#include "gsscale/export.h"
#include "gsscale/gaussians.h"
#include "gsscale/train_stats.h"

namespace gss {

struct EvalOptions {
  std::array<float, 3> background = {0.f, 0.f, 0.f};
  int sh_degree = -1;          // SH degree evaluated; -1 = all the model has
  std::string comparison_dir;  // non-empty: also write <dir>/<view>.png, truth | render | error x4
};

// The model goes to the device whole. EvalResult::step is 0; gaussians is the model's size; with no
// test views the means are 0. Throws gss::InputError for a model with NaN/inf values.
GSS_API EvalResult evaluate_model(Context& ctx, const Dataset& dataset, const GaussianSet& model,
                                  const EvalOptions& options = {});

// metrics.json (psnr, ssim, lpips: null, num_gaussians, steps, wall_s, the context's peak device and
// mapped bytes and the device peak per owner, per_image), written to a temp file and renamed into place.
// Throws gss::Error naming the file when it cannot be written.
GSS_API void write_metrics(const std::string& path, const Context& ctx, const EvalResult& result,
                           double wall_seconds);

}  // namespace gss
