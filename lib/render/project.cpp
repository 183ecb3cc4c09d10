#include "render/project.h"

#include <cmath>
#include <string>

#include "render/lanes.h"

namespace gss {

cl_float16 viewmat_arg(const Camera& cam) {
  cl_float16 v;
  for (int i = 0; i < 16; ++i) v.s[i] = cam.viewmat[i];
  return v;
}

cl_float4 intrinsics_arg(const Camera& cam) { return cl_float4{{cam.fx, cam.fy, cam.cx, cam.cy}}; }

cl_float4 camera_center_arg(const Camera& cam) {
  // x_cam = R x + t  ->  centre = -R^-1 t. R is inverted as a general 3x3 matrix (not transposed) because
  // a float32 rotation is not exactly orthonormal; this matches torch.inverse(viewmat) as gsplat uses.
  double R[9], t[3];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) R[3 * i + j] = cam.viewmat[4 * i + j];
    t[i] = cam.viewmat[4 * i + 3];
  }
  const double det = R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6]) +
                     R[2] * (R[3] * R[7] - R[4] * R[6]);
  double inv[9] = {R[4] * R[8] - R[5] * R[7], R[2] * R[7] - R[1] * R[8], R[1] * R[5] - R[2] * R[4],
                   R[5] * R[6] - R[3] * R[8], R[0] * R[8] - R[2] * R[6], R[2] * R[3] - R[0] * R[5],
                   R[3] * R[7] - R[4] * R[6], R[1] * R[6] - R[0] * R[7], R[0] * R[4] - R[1] * R[3]};
  cl_float4 c{{0, 0, 0, 0}};
  for (int i = 0; i < 3; ++i)
    c.s[i] = static_cast<float>(-(inv[3 * i] * t[0] + inv[3 * i + 1] * t[1] + inv[3 * i + 2] * t[2]) / det);
  return c;
}

namespace {

Projection projection_buffers(Context& ctx, uint32_t n) {
  Projection p;
  p.n = n;
  p.means2d = Buffer(ctx, "projection", n * 2 * sizeof(float));
  p.depths = Buffer(ctx, "projection", n * sizeof(float));
  p.conics = Buffer(ctx, "projection", n * 3 * sizeof(float));
  p.radii = Buffer(ctx, "projection", n * 2 * sizeof(int));
  p.opacities = Buffer(ctx, "projection", n * sizeof(float));
  return p;
}

}  // namespace

Projection project_unpack(Context& ctx, const Buffer& packed, const Buffer& opacity_logits, uint32_t n) {
  if (packed.bytes() != size_t(n) * 8 * sizeof(float))
    throw Error("project_unpack: " + std::to_string(packed.bytes()) + " bytes of projections for " +
                std::to_string(n) + " Gaussians");
  Projection p = projection_buffers(ctx, n);
  if (n == 0) return p;
  cl_kernel k = ctx.impl().kernel("project.cl", "project_unpack");
  set_kernel_args(k, packed.mem(), opacity_logits.mem(), cl_uint(n), p.means2d.mem(), p.depths.mem(), p.conics.mem(),
                  p.radii.mem(), p.opacities.mem());
  const size_t global = n;
  enqueue_kernel(ctx.compute_queue(), k, "project_unpack", 1, &global, nullptr);
  return p;
}

Projection project_fwd(Context& ctx, const GaussianBuffers& g, const Camera& cam, const ProjectParams& params) {
  Projection p = projection_buffers(ctx, g.n);
  if (g.n == 0) return p;
  const int lanes = gaussian_lanes(ctx);
  cl_kernel k = ctx.impl().kernel("project.cl", "project_fwd", lanes_option(lanes));
  set_kernel_args(k, g.means->mem(), g.quats->mem(), g.log_scales->mem(), g.opacity_logits->mem(), cl_uint(g.n),
                  viewmat_arg(cam), intrinsics_arg(cam), cl_int(cam.width), cl_int(cam.height), params.eps2d,
                  params.near_plane, params.far_plane, p.means2d.mem(), p.depths.mem(), p.conics.mem(),
                  p.radii.mem(), p.opacities.mem());
  enqueue_lanes(ctx, k, "project_fwd", g.n, lanes);
  return p;
}

ProjectGrads project_bwd(Context& ctx, const GaussianBuffers& g, const Projection& proj, const Camera& cam,
                         const ProjectParams& params, const Buffer& v_means2d, const Buffer& v_conics,
                         const Buffer* v_depths, const Buffer* v_opacities) {
  ProjectGrads r;
  r.v_means = Buffer(ctx, "gradients", g.n * 3 * sizeof(float));
  r.v_quats = Buffer(ctx, "gradients", g.n * 4 * sizeof(float));
  r.v_log_scales = Buffer(ctx, "gradients", g.n * 3 * sizeof(float));
  r.v_opacity_logits = Buffer(ctx, "gradients", g.n * sizeof(float));
  if (g.n == 0) return r;
  const int lanes = gaussian_lanes(ctx);
  cl_kernel k = ctx.impl().kernel("project.cl", "project_bwd", lanes_option(lanes));
  const cl_mem no_buffer = nullptr;
  set_kernel_args(k, g.means->mem(), g.quats->mem(), g.log_scales->mem(), proj.opacities.mem(), proj.radii.mem(),
                  cl_uint(g.n), viewmat_arg(cam), intrinsics_arg(cam), cl_int(cam.width), cl_int(cam.height),
                  params.eps2d, v_means2d.mem(), v_conics.mem(), v_depths ? v_depths->mem() : no_buffer,
                  v_opacities ? v_opacities->mem() : no_buffer, r.v_means.mem(), r.v_quats.mem(),
                  r.v_log_scales.mem(), r.v_opacity_logits.mem());
  enqueue_lanes(ctx, k, "project_bwd", g.n, lanes);
  return r;
}

}  // namespace gss
