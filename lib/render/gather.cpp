#include "render/gather.h"

#include "render/scan.h"

namespace gss {

VisibleSet cull_visible(Context& ctx, const GaussianBuffers& g, const Camera& cam, const ProjectParams& params) {
  VisibleSet set;
  if (g.n == 0) return set;
  Buffer flags(ctx, "culling", size_t(g.n) * sizeof(uint32_t));
  cl_kernel k = ctx.kernel("project.cl", "project_visible");
  set_kernel_args(k, g.means->mem(), g.quats->mem(), g.log_scales->mem(), cl_uint(g.n), viewmat_arg(cam),
                  intrinsics_arg(cam), cl_int(cam.width), cl_int(cam.height), params.eps2d, params.near_plane,
                  params.far_plane, flags.mem());
  const size_t global = g.n;
  enqueue_kernel(ctx.compute_queue(), k, "project_visible", 1, &global, nullptr);
  Buffer offsets(ctx, "culling", (size_t(g.n) + 1) * sizeof(uint32_t));
  exclusive_scan(ctx, flags, offsets, g.n);
  offsets.read(&set.count, sizeof(uint32_t), size_t(g.n) * sizeof(uint32_t));
  set.ids = Buffer(ctx, "visible ids", size_t(set.count) * sizeof(uint32_t));
  cl_kernel c = ctx.kernel("gather.cl", "compact_ids");
  set_kernel_args(c, flags.mem(), offsets.mem(), cl_uint(g.n), set.ids.mem());
  enqueue_kernel(ctx.compute_queue(), c, "compact_ids", 1, &global, nullptr);
  set.slots = Buffer(ctx, "visible ids", size_t(g.n) * sizeof(int32_t));
  cl_kernel sm = ctx.kernel("gather.cl", "slot_map");
  set_kernel_args(sm, flags.mem(), offsets.mem(), cl_uint(g.n), set.slots.mem());
  enqueue_kernel(ctx.compute_queue(), sm, "slot_map", 1, &global, nullptr);
  set.host = set.ids.download<uint32_t>(set.count);
  return set;
}

Buffer gather_rows(Context& ctx, const Buffer& src, const VisibleSet& set, uint32_t width, const char* owner) {
  Buffer dst(ctx, owner, size_t(set.count) * width * sizeof(float));
  if (set.count == 0) return dst;
  cl_kernel k = ctx.kernel("gather.cl", "gather_rows");
  set_kernel_args(k, src.mem(), set.ids.mem(), cl_uint(set.count), cl_uint(width), dst.mem());
  const size_t global = set.count;
  enqueue_kernel(ctx.compute_queue(), k, "gather_rows", 1, &global, nullptr);
  return dst;
}

}  // namespace gss
