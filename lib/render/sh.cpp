#include "render/sh.h"

#include "render/project.h"

namespace gss {

Buffer sh_fwd(Context& ctx, const Buffer& means, const Buffer& sh_coeffs, uint32_t n, int K, int degree,
              const Camera& cam) {
  Buffer colors(ctx, "colors", n * 3 * sizeof(float));
  if (n == 0) return colors;
  cl_kernel k = ctx.impl().kernel("sh.cl", "sh_fwd");
  set_kernel_args(k, means.mem(), sh_coeffs.mem(), cl_uint(n), cl_int(K), cl_int(degree), camera_center_arg(cam),
                  colors.mem());
  const size_t global = n;
  enqueue_kernel(ctx.compute_queue(), k, "sh_fwd", 1, &global, nullptr);
  return colors;
}

Buffer sh_bwd(Context& ctx, const Buffer& means, const Buffer& sh_coeffs, const Buffer& radii, uint32_t n, int K,
              int degree, const Camera& cam, const Buffer& v_colors, Buffer& v_means, float* v_sh_host) {
  const size_t bytes = size_t(n) * K * 3 * sizeof(float);
  Buffer v_sh = v_sh_host ? Buffer::wrap_host(ctx, "gradients", v_sh_host, bytes) : Buffer(ctx, "gradients", bytes);
  if (n == 0) return v_sh;
  cl_kernel k = ctx.impl().kernel("sh.cl", "sh_bwd");
  set_kernel_args(k, means.mem(), sh_coeffs.mem(), radii.mem(), cl_uint(n), cl_int(K), cl_int(degree),
                  camera_center_arg(cam), v_colors.mem(), v_sh.mem(), v_means.mem());
  const size_t global = n;
  enqueue_kernel(ctx.compute_queue(), k, "sh_bwd", 1, &global, nullptr);
  return v_sh;
}

}  // namespace gss
