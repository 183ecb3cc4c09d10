// Host side of SH colour evaluation (cl/sh.cl).
#pragma once
#include <cstdint>

#include "gsscale/camera.h"
#include "runtime/buffer.h"
#include "runtime/context.h"

namespace gss {

// colors [N, 3] = max(SH_degree(mean - campos) + 0.5, 0); sh_coeffs [N, K, 3].
Buffer sh_fwd(Context& ctx, const Buffer& means, const Buffer& sh_coeffs, uint32_t n, int K, int degree,
              const Camera& cam);

// Returns v_sh_coeffs [N, K, 3] and adds the view-direction gradient into v_means [N, 3]. v_sh_host: host
// memory of [N, K, 3] floats that the returned buffer wraps (Buffer::wrap_host; sync_host() before reading
// it there); null: a device buffer.
Buffer sh_bwd(Context& ctx, const Buffer& means, const Buffer& sh_coeffs, const Buffer& radii, uint32_t n, int K,
              int degree, const Camera& cam, const Buffer& v_colors, Buffer& v_means, float* v_sh_host = nullptr);

}  // namespace gss
