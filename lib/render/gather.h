// Host side of cl/gather.cl and device culling: which Gaussians a view sees, and moving their rows
// between full-model buffers and compact subset buffers.
#pragma once
#include <cstdint>
#include <vector>

#include "gsscale/camera.h"
#include "render/project.h"
#include "render/window.h"
#include "runtime/buffer.h"
#include "runtime/context.h"

namespace gss {

struct VisibleSet {
  uint32_t count = 0;
  Buffer ids;                  // [M] uint on the device, ascending
  std::vector<uint32_t> host;  // the same ids on the host
  Buffer slots;                // [N] int on the device: slots[ids[j]] = j, -1 for the others
  // [M, 8] float, optional (the cull index fills it, cull_visible does not): each visible Gaussian's
  // projection under the cull's camera and ProjectParams, as project_fwd would compute it (the same bits;
  // cl/projection_math.cl store_projections), so a render of these rows need not project them again.
  Buffer projected;
};

// The Gaussians with non-zero radii in `cam` (exactly those project_fwd would keep), from geometry only;
// with a window, those a render of that window keeps (render_forward with RenderSettings::window).
VisibleSet cull_visible(Context& ctx, const GaussianBuffers& geometry, const Camera& cam,
                        const ProjectParams& params = {}, const PixelRect& window = {});

// How many Gaussians cull_visible would return (no id lists are built).
uint32_t count_visible(Context& ctx, const GaussianBuffers& geometry, const Camera& cam,
                       const ProjectParams& params = {}, const PixelRect& window = {});

// dst[j, :] = src[ids[j], :] for rows of `width` 32-bit values (floats or ints, copied as bits); dst is
// allocated [M, width] under `owner`.
Buffer gather_rows(Context& ctx, const Buffer& src, const VisibleSet& set, uint32_t width, const char* owner);

// dst[rows[j], :] += src[j, :] for j < m, rows of `width` floats; `rows` (uint) must not repeat a row.
void scatter_add_rows(Context& ctx, const Buffer& src, const Buffer& rows, uint32_t m, uint32_t width, Buffer& dst);
}  // namespace gss
