// The render pipeline on the device, forward and backward:
//   project -> SH colours -> bin + sort -> raster forward   |   raster backward -> project + SH backward.
// Each stage's kernel lives in cl/, its host side in lib/render/<stage>.cpp.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "core/camera.h"
#include "core/gaussians.h"
#include "render/bin.h"
#include "render/project.h"
#include "render/raster.h"
#include "render/stage_timer.h"
#include "render/window.h"
#include "runtime/buffer.h"
#include "runtime/context.h"
#include "gsscale/export.h"

namespace gss {

struct DeviceScene {  // the free parameters, device-resident
  uint32_t n = 0;
  int sh_degree = 0;  // coefficients stored: K = (sh_degree + 1)^2
  Buffer means;           // [N, 3]
  Buffer quats;           // [N, 4]
  Buffer log_scales;      // [N, 3]
  Buffer opacity_logits;  // [N]
  Buffer sh_coeffs;       // [N, K, 3]

  int K() const { return sh_coeff_count(sh_degree); }
  GaussianBuffers geometry() const { return {n, &means, &quats, &log_scales, &opacity_logits}; }
};

// Uploads a scene; throws gss::InputError when a value is NaN or infinite (naming the Gaussian and field)
// or the arrays disagree in size.
GSS_API DeviceScene upload_scene(Context& ctx, const GaussianSet& gaussians);

struct RenderSettings {
  std::array<float, 3> background = {0.f, 0.f, 0.f};
  int sh_degree = -1;  // degree evaluated; -1 = all the scene has
  ProjectParams projection;
  TileCulling tile_culling = TileCulling::alpha_reach;  // radius_box reproduces gsplat's intersection lists
  PixelRect window;  // empty: the whole view; else only this tile-aligned window (the image is its size)
};

struct Frame {  // everything the forward pass produced, kept for the backward pass
  Camera camera;
  RenderSettings settings;
  Projection projection;
  Buffer colors;  // [N, 3]
  TileBins bins;
  RasterImage image;
};

Frame render_forward(Context& ctx, const DeviceScene& scene, const Camera& cam, const RenderSettings& settings,
                     StageTimer* timer = nullptr);

struct SceneGrads {
  ProjectGrads geometry;  // v_means (incl. the SH view-direction path), v_quats, v_log_scales, v_opacity_logits
  Buffer v_sh_coeffs;     // [N, K, 3]
  RasterGrads raster;     // the 2D gradients on the way
};

// v_render [H, W, 3]; v_alphas [H, W] or null; v_depths [N] or null (extra cotangent on the depths).
SceneGrads render_backward(Context& ctx, const DeviceScene& scene, const Frame& frame, const Buffer& v_render,
                           const Buffer* v_alphas = nullptr, const Buffer* v_depths = nullptr,
                           StageTimer* timer = nullptr);

// Host copy of the rendered image [H, W, 3].
std::vector<float> download_render(const Frame& frame);

}  // namespace gss
