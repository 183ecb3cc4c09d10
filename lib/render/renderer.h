// The render pipeline on the device, forward and backward:
//   project -> SH colours -> bin + sort -> raster forward   |   raster backward -> project + SH backward.
// Each stage's kernel lives in cl/, its host side in lib/render/<stage>.cpp.
#pragma once
#include <array>
#include <cstdint>
#include <vector>

#include "gsscale/camera.h"
#include "gsscale/gaussians.h"
#include "render/bin.h"
#include "render/project.h"
#include "render/raster.h"
#include "render/stage_timer.h"
#include "render/window.h"
#include "runtime/buffer.h"
#include "runtime/context.h"

namespace gss {

struct SceneBuffers {  // the free parameters, device-resident (what a public gss::DeviceScene holds)
  uint32_t n = 0;
  int sh_degree = 0;  // coefficients stored: K = (sh_degree + 1)^2
  Buffer means;           // [N, 3]
  Buffer quats;           // [N, 4]
  Buffer log_scales;      // [N, 3]
  Buffer opacity_logits;  // [N]
  Buffer sh_coeffs;       // [N, K, 3]
  // Optional, not owned: these Gaussians' projections for the camera and ProjectParams they are rendered
  // with ([N, 8], VisibleSet::projected); render_forward then unpacks them instead of projecting.
  const Buffer* projected = nullptr;

  int K() const { return sh_coeff_count(sh_degree); }
  GaussianBuffers geometry() const { return {n, &means, &quats, &log_scales, &opacity_logits}; }
};

// Uploads a scene; throws gss::InputError when a value is NaN or infinite (naming the Gaussian and field)
// or the arrays disagree in size.
SceneBuffers upload_scene_buffers(Context& ctx, const GaussianSet& gaussians);

struct Frame {  // everything the forward pass produced, kept for the backward pass
  Camera camera;
  RenderSettings settings;
  Projection projection;
  Buffer colors;  // [N, 3]
  TileBins bins;
  RasterImage image;
};

Frame render_forward(Context& ctx, const SceneBuffers& scene, const Camera& cam, const RenderSettings& settings,
                     StageTimer* timer = nullptr);

struct SceneGrads {
  ProjectGrads geometry;  // v_means (incl. the SH view-direction path), v_quats, v_log_scales, v_opacity_logits
  Buffer v_sh_coeffs;     // [N, K, 3]
  RasterGrads raster;     // the 2D gradients on the way
};

// v_render [H, W, 3]; v_alphas [H, W] or null; v_depths [N] or null (extra cotangent on the depths);
// v_sh_host: host memory the SH gradients are written into (sh_bwd), or null.
SceneGrads render_backward(Context& ctx, const SceneBuffers& scene, const Frame& frame, const Buffer& v_render,
                           const Buffer* v_alphas = nullptr, const Buffer* v_depths = nullptr,
                           StageTimer* timer = nullptr, float* v_sh_host = nullptr);

// Host copy of the rendered image [H, W, 3].
std::vector<float> download_render(const Frame& frame);

}  // namespace gss
