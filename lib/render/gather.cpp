#include "render/gather.h"

#include "render/lanes.h"
#include "render/scan.h"

namespace gss {

namespace {

struct Flags {
  Buffer flags;    // [N] 0/1
  Buffer offsets;  // [N + 1] exclusive scan of flags
  uint32_t count = 0;
};

Flags visibility(Context& ctx, const GaussianBuffers& g, const Camera& cam, const ProjectParams& params,
                 const PixelRect& window) {
  Flags f;
  const PixelRect w = window.empty() ? whole_view(cam) : window;
  check_window(w, cam);
  f.flags = Buffer(ctx, "culling", size_t(g.n) * sizeof(uint32_t));
  const int lanes = gaussian_lanes(ctx);
  cl_kernel k = ctx.impl().kernel("gather.cl", "project_visible", lanes_option(lanes));
  set_kernel_args(k, g.means->mem(), g.quats->mem(), g.log_scales->mem(), cl_uint(g.n), viewmat_arg(cam),
                  intrinsics_arg(cam), cl_int(cam.width), cl_int(cam.height), params.eps2d, params.near_plane,
                  params.far_plane, rect_arg(w), f.flags.mem());
  enqueue_lanes(ctx, k, "project_visible", g.n, lanes);
  f.offsets = Buffer(ctx, "culling", (size_t(g.n) + 1) * sizeof(uint32_t));
  exclusive_scan(ctx, f.flags, f.offsets, g.n);
  f.offsets.read(&f.count, sizeof(uint32_t), size_t(g.n) * sizeof(uint32_t));
  return f;
}

}  // namespace

uint32_t count_visible(Context& ctx, const GaussianBuffers& g, const Camera& cam, const ProjectParams& params,
                       const PixelRect& window) {
  return g.n == 0 ? 0 : visibility(ctx, g, cam, params, window).count;
}

VisibleSet cull_visible(Context& ctx, const GaussianBuffers& g, const Camera& cam, const ProjectParams& params,
                        const PixelRect& window) {
  VisibleSet set;
  if (g.n == 0) return set;
  const Flags f = visibility(ctx, g, cam, params, window);
  const Buffer& flags = f.flags;
  const Buffer& offsets = f.offsets;
  const size_t global = g.n;
  set.count = f.count;
  set.ids = Buffer(ctx, "visible ids", size_t(set.count) * sizeof(uint32_t));
  cl_kernel c = ctx.impl().kernel("gather.cl", "compact_ids");
  set_kernel_args(c, flags.mem(), offsets.mem(), cl_uint(g.n), set.ids.mem());
  enqueue_kernel(ctx.compute_queue(), c, "compact_ids", 1, &global, nullptr);
  set.slots = Buffer(ctx, "visible ids", size_t(g.n) * sizeof(int32_t));
  cl_kernel sm = ctx.impl().kernel("gather.cl", "slot_map");
  set_kernel_args(sm, flags.mem(), offsets.mem(), cl_uint(g.n), set.slots.mem());
  enqueue_kernel(ctx.compute_queue(), sm, "slot_map", 1, &global, nullptr);
  set.host = set.ids.download<uint32_t>(set.count);
  return set;
}

Buffer gather_rows(Context& ctx, const Buffer& src, const VisibleSet& set, uint32_t width, const char* owner) {
  Buffer dst(ctx, owner, size_t(set.count) * width * sizeof(float));
  if (set.count == 0) return dst;
  cl_kernel k = ctx.impl().kernel("gather.cl", "gather_rows");
  set_kernel_args(k, src.mem(), set.ids.mem(), cl_uint(set.count), cl_uint(width), dst.mem());
  const size_t global = set.count;
  enqueue_kernel(ctx.compute_queue(), k, "gather_rows", 1, &global, nullptr);
  return dst;
}

void scatter_add_rows(Context& ctx, const Buffer& src, const Buffer& rows, uint32_t m, uint32_t width, Buffer& dst) {
  if (m == 0) return;
  cl_kernel k = ctx.impl().kernel("gather.cl", "scatter_add_rows");
  set_kernel_args(k, src.mem(), rows.mem(), cl_uint(m), cl_uint(width), dst.mem());
  const size_t global = m;
  enqueue_kernel(ctx.compute_queue(), k, "scatter_add_rows", 1, &global, nullptr);
}

}  // namespace gss
