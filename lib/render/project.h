// Host side of the projection stage (cl/project.cl).
#pragma once
#include <cstdint>

#include "gsscale/camera.h"
#include "gsscale/render.h"
#include "runtime/buffer.h"
#include "runtime/context.h"

namespace gss {

struct Projection {
  uint32_t n = 0;
  Buffer means2d;    // [N, 2] float
  Buffer depths;     // [N] float
  Buffer conics;     // [N, 3] float
  Buffer radii;      // [N, 2] int, (0, 0) = culled
  Buffer opacities;  // [N] float, sigmoid(logit)
};

struct GaussianBuffers {  // the free parameters on the device
  uint32_t n = 0;
  const Buffer* means = nullptr;           // [N, 3]
  const Buffer* quats = nullptr;           // [N, 4]
  const Buffer* log_scales = nullptr;      // [N, 3]
  const Buffer* opacity_logits = nullptr;  // [N]
};

Projection project_fwd(Context& ctx, const GaussianBuffers& g, const Camera& cam, const ProjectParams& params = {});

// project_fwd's result from projections already computed ([n, 8] records, VisibleSet::projected) and the
// opacity logits.
Projection project_unpack(Context& ctx, const Buffer& packed, const Buffer& opacity_logits, uint32_t n);

struct ProjectGrads {
  Buffer v_means;           // [N, 3]
  Buffer v_quats;           // [N, 4]
  Buffer v_log_scales;      // [N, 3]
  Buffer v_opacity_logits;  // [N]
};

// v_depths and v_opacities may be null (zero cotangent).
ProjectGrads project_bwd(Context& ctx, const GaussianBuffers& g, const Projection& proj, const Camera& cam,
                         const ProjectParams& params, const Buffer& v_means2d, const Buffer& v_conics,
                         const Buffer* v_depths, const Buffer* v_opacities);

// Kernel arguments shared by the stages.
cl_float16 viewmat_arg(const Camera& cam);
cl_float4 intrinsics_arg(const Camera& cam);
// Camera centre in world coordinates, computed in double as inverse(viewmat)[:3, 3].
cl_float4 camera_center_arg(const Camera& cam);

}  // namespace gss
