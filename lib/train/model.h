// The trainable, device-resident model (offload mode "none"): the free parameters with their Adam
// moments, and the per-Gaussian gradient statistics densification reads. Every buffer holds `n` rows.
#pragma once
#include <cstdint>

#include "gsscale/gaussians.h"
#include "optim/adam.h"
#include "render/renderer.h"
#include "runtime/context.h"

namespace gss {

struct TrainableScene {
  SceneBuffers params;  // means [N,3], quats [N,4], log_scales [N,3], opacity_logits [N], sh_coeffs [N,K,3]
  AdamState means_adam, quats_adam, log_scales_adam, opacity_adam, sh_adam;  // same shapes as the params
  Buffer grad2d_sum;   // [N] float: sum over steps of |dL/dmean2d| in NDC-normalized units (gsplat)
  Buffer grad2d_count; // [N] uint: steps in which the Gaussian was visible
  Buffer screen_size_max;  // [N] float: largest pixel radius / larger image side in a view since the last refine
  uint32_t size() const { return params.n; }
};

// Uploads a host scene (its SH degree fixes K for the whole run) with zero moments and statistics. Without
// appearance (gsscale mode: it lives on the host) the opacity and SH buffers and their moments stay empty.
TrainableScene make_trainable_scene(Context& ctx, const GaussianSet& gaussians, bool with_appearance = true);

// Host copy of the parameters (for PLY output and checkpoints).
GaussianSet download_gaussians(const TrainableScene& scene);

}  // namespace gss
