#include "render/cull_index.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <numeric>
#include <vector>

#include "core/env.h"
#include "core/morton.h"
#include "gsscale/errors.h"
#include "render/lanes.h"
#include "render/scan.h"
#include "render/sort.h"

namespace gss {
namespace {

// A cell holds kCullCellSize Gaussians; the Morton order drifts from the geometry as the means move, so the
// index is rebuilt (not only refit) after this many refits even when the model keeps its size.
constexpr uint64_t kRebuildEvery = 1000;
constexpr int kMortonBits = 10;     // per axis: 30-bit codes
constexpr int kScaleClassBits = 4;  // above them; non-finite means get the next bit (sorted last)

bool env_enabled() { return env_flag("GSS_CULL_INDEX", true); }

// b, reallocated when it does not hold `bytes` (the cull's scratch keeps its buffers across views).
Buffer& sized(Buffer& b, Context& ctx, const char* owner, size_t bytes) {
  if (b.bytes() != bytes) b = Buffer(ctx, owner, bytes);
  return b;
}

bool usable_mean(const float* m) {
  for (int i = 0; i < 3; ++i)
    if (!std::isfinite(m[i]) || std::fabs(m[i]) > 1e30f) return false;
  return true;
}

// The six sides of a view for cull_cells, each (n.x, n.y, n.z, k, offset, K, 0, 0) (cl/cull.cl side_meets),
// and the camera centre. Derivation (docs/offload.md): project_visible keeps a Gaussian at camera-space p
// only if near < p.z < far and, for the window [x0, x1) x [y0, y1), fx p.x / p.z + cx + rx > x0 (and the
// three like it), with rx = ceil(3.33 sqrt(cov2d.x)) < 3.33 (fx / z) sqrt(1 + Lx^2) sigma smax + B, where
// Lx bounds the clamped |tx / z| of the Jacobian, sigma bounds the view rotation's norm and
// B = 3.33 sqrt(eps2d) + 1 covers the dilation and the ceil. Times z > 0 each side is linear in p:
// a . p + kx smax > 0; with p = R (m - C) it is linear in the world mean m, so the largest value over a
// box of means is n . (mid - C) + |n| . half, and the cell's largest scale bounds smax. Factors 1.001 and
// the margin 1e-5 * (K |values| + k S) (cl/cull.cl) are far above the float rounding of both sides.
}  // namespace

struct CullIndex::Sides {
  cl_float16 a, b, c;
  cl_float4 centre;
};

namespace {

bool view_sides(const Camera& cam, const ProjectParams& params, const PixelRect& w, CullIndex::Sides& out) {
  const double fx = cam.fx, fy = cam.fy, cx = cam.cx, cy = cam.cy;
  const double near_plane = params.near_plane, far_plane = params.far_plane;
  if (!(fx > 0) || !(fy > 0) || !std::isfinite(fx) || !std::isfinite(fy) || !std::isfinite(cx) || !std::isfinite(cy) ||
      !(near_plane > 0) || !std::isfinite(near_plane) || std::isnan(far_plane) || std::isnan(params.eps2d))
    return false;
  double R[9], t[3];
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) R[3 * i + j] = cam.viewmat[4 * i + j];
    t[i] = cam.viewmat[4 * i + 3];
  }
  for (double v : R)
    if (!std::isfinite(v)) return false;
  for (double v : t)
    if (!std::isfinite(v)) return false;
  const double det =
      R[0] * (R[4] * R[8] - R[5] * R[7]) - R[1] * (R[3] * R[8] - R[5] * R[6]) + R[2] * (R[3] * R[7] - R[4] * R[6]);
  if (!(std::fabs(det) > 1e-12)) return false;
  const double inv[9] = {R[4] * R[8] - R[5] * R[7], R[2] * R[7] - R[1] * R[8], R[1] * R[5] - R[2] * R[4],
                         R[5] * R[6] - R[3] * R[8], R[0] * R[8] - R[2] * R[6], R[2] * R[3] - R[0] * R[5],
                         R[3] * R[7] - R[4] * R[6], R[1] * R[6] - R[0] * R[7], R[0] * R[4] - R[1] * R[3]};
  double C[3];
  for (int i = 0; i < 3; ++i) C[i] = -(inv[3 * i] * t[0] + inv[3 * i + 1] * t[1] + inv[3 * i + 2] * t[2]) / det;
  // ||R||_2^2 <= the largest Gershgorin row sum of R^T R.
  double sigma2 = 0;
  for (int i = 0; i < 3; ++i) {
    double row = 0;
    for (int j = 0; j < 3; ++j) {
      double d = 0;
      for (int k = 0; k < 3; ++k) d += R[3 * k + i] * R[3 * k + j];
      row += std::fabs(d);
    }
    sigma2 = std::max(sigma2, row);
  }
  const double sigma = std::sqrt(sigma2);
  const double W = cam.width, H = cam.height;
  const double tanx = 0.5 * W / fx, tany = 0.5 * H / fy;
  const double Lx = std::max(std::fabs((W - cx) / fx + 0.3 * tanx), std::fabs(cx / fx + 0.3 * tanx));
  const double Ly = std::max(std::fabs((H - cy) / fy + 0.3 * tany), std::fabs(cy / fy + 0.3 * tany));
  const double slack = 1.001;
  const double kx = 3.33 * fx * std::sqrt(1 + Lx * Lx) * sigma * slack;
  const double ky = 3.33 * fy * std::sqrt(1 + Ly * Ly) * sigma * slack;
  const double B = 3.33 * std::sqrt(std::max(double(params.eps2d), 0.0)) * slack + 1.01;
  const double s3 = std::sqrt(3.0) * sigma;
  struct Side {
    double a[3], k, offset, K;
  };
  const Side sides[6] = {
      {{fx, 0, cx + B - w.x0}, kx, 0, s3 * (fx + std::fabs(cx) + std::fabs(w.x0) + B + 1)},
      {{-fx, 0, w.x1 - cx + B}, kx, 0, s3 * (fx + std::fabs(cx) + std::fabs(w.x1) + B + 1)},
      {{0, fy, cy + B - w.y0}, ky, 0, s3 * (fy + std::fabs(cy) + std::fabs(w.y0) + B + 1)},
      {{0, -fy, w.y1 - cy + B}, ky, 0, s3 * (fy + std::fabs(cy) + std::fabs(w.y1) + B + 1)},
      {{0, 0, 1}, 0, -near_plane, s3 + 1},
      {{0, 0, -1}, 0, std::min(far_plane, 1e30), s3 + 1},
  };
  std::array<float, 48> packed{};
  for (int s = 0; s < 6; ++s) {
    for (int j = 0; j < 3; ++j) {  // world normal n = R^T a
      double n = 0;
      for (int i = 0; i < 3; ++i) n += R[3 * i + j] * sides[s].a[i];
      packed[size_t(8 * s + j)] = float(n);
    }
    packed[size_t(8 * s + 3)] = float(sides[s].k);
    packed[size_t(8 * s + 4)] = float(sides[s].offset);
    packed[size_t(8 * s + 5)] = float(sides[s].K);
  }
  std::memcpy(out.a.s, packed.data(), 16 * sizeof(float));
  std::memcpy(out.b.s, packed.data() + 16, 16 * sizeof(float));
  std::memcpy(out.c.s, packed.data() + 32, 16 * sizeof(float));
  out.centre = cl_float4{{float(C[0]), float(C[1]), float(C[2]), 0.f}};
  return true;
}

}  // namespace

CullIndex::CullIndex() : enabled_(env_enabled()) {}

bool CullIndex::same_model(const GaussianBuffers& g) const {
  return built_ && g.n == n_ && g.means->mem() == means_ && g.quats->mem() == quats_ &&
         g.log_scales->mem() == log_scales_;
}

void CullIndex::release() {
  built_ = false;
  scratch_ = Scratch();
  spare_slots_ = Buffer();
  spare_ids_ = Buffer();
  spare_count_ = 0;
  perm_ = Buffer();
  cell_of_ = Buffer();
  bounds_ = Buffer();
  dirty_ = Buffer();
  group_bounds_ = Buffer();
  group_dirty_ = Buffer();
  stats_.device_bytes = 0;
}

void CullIndex::build(Context& ctx, const GaussianBuffers& g) {
  release();
  const uint32_t n = g.n;
  // Morton codes of the means in their bounding box (host: one download of the means per build).
  const std::vector<float> means = g.means->download<float>(size_t(n) * 3);
  float lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
  for (uint32_t i = 0; i < n; ++i) {
    const float* m = means.data() + size_t(i) * 3;
    if (!usable_mean(m)) continue;
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], m[a]);
      hi[a] = std::max(hi[a], m[a]);
    }
  }
  // Key: the scale class (the largest scale's octave relative to the box, 16 classes) above the Morton
  // code, so a cell holds Gaussians of similar size: one large Gaussian does not widen a cell of small ones.
  const std::vector<float> log_scales = g.log_scales->download<float>(size_t(n) * 3);
  double extent = 0;
  for (int a = 0; a < 3; ++a) extent = std::max(extent, double(hi[a]) - double(lo[a]));
  const double log2_extent = std::log2(std::max(extent, 1e-30));
  std::vector<uint64_t> keys(n);
  const double cells_per_axis = double(1u << kMortonBits);
  for (uint32_t i = 0; i < n; ++i) {
    const float* m = means.data() + size_t(i) * 3;
    if (!usable_mean(m)) {
      keys[i] = uint64_t(1) << (3 * kMortonBits + kScaleClassBits);
      continue;
    }
    uint64_t code = 0;
    for (int a = 0; a < 3; ++a) {
      const double e = double(hi[a]) - double(lo[a]);
      const double q = e > 0 ? (double(m[a]) - lo[a]) / e * cells_per_axis : 0.0;
      const uint32_t qi = uint32_t(std::clamp(q, 0.0, cells_per_axis - 1));
      code |= spread_bits3(qi, kMortonBits) << a;
    }
    const float* ls = log_scales.data() + size_t(i) * 3;
    const double octave = std::max({double(ls[0]), double(ls[1]), double(ls[2])}) / std::log(2.0) - log2_extent;
    const double classes = double(1u << kScaleClassBits);
    const uint64_t scale_class =
        std::isnan(octave) ? 0 : uint64_t(std::clamp(std::floor(octave + classes), 0.0, classes - 1));
    keys[i] = (scale_class << (3 * kMortonBits)) | code;
  }
  std::vector<uint32_t> ids(n);
  std::iota(ids.begin(), ids.end(), 0u);
  Buffer key_buffer = make_buffer(ctx, "cull index build", keys);
  perm_ = make_buffer(ctx, "cull index", ids);
  radix_sort(ctx, key_buffer, perm_, n, 3 * kMortonBits + kScaleClassBits + 1);  // stable: equal codes keep id order
  cells_ = (n + kCullCellSize - 1) / kCullCellSize;
  // cell_of[g]: the cell of Gaussian g, for cull_check's pass in id order.
  {
    const std::vector<uint32_t> perm = perm_.download<uint32_t>(n);
    std::vector<uint32_t> cell_of(n);
    for (uint32_t s = 0; s < n; ++s) cell_of[perm[s]] = s / kCullCellSize;
    cell_of_ = make_buffer(ctx, "cull index", cell_of);
  }
  bounds_ = Buffer(ctx, "cull index", size_t(cells_) * 8 * sizeof(float));
  dirty_ = Buffer(ctx, "cull index", size_t(cells_) * sizeof(uint32_t));
  dirty_.fill_u32(1u);
  groups_ = (cells_ + kCullGroupCells - 1) / kCullGroupCells;
  group_bounds_ = Buffer(ctx, "cull index", size_t(groups_) * 8 * sizeof(float));
  group_dirty_ = Buffer(ctx, "cull index", size_t(groups_) * sizeof(uint32_t));
  group_dirty_.fill_zero();  // every cell is refitted below, and marks its group
  min_tolerance_ = float(1e-6 * std::max(extent, 1e-30));
  n_ = n;
  means_ = g.means->mem();
  quats_ = g.quats->mem();
  log_scales_ = g.log_scales->mem();
  built_ = true;
  refits_since_build_ = 0;
  ++stats_.builds;
  stats_.cells = cells_;
  stats_.groups = groups_;
  stats_.device_bytes = perm_.bytes() + cell_of_.bytes() + bounds_.bytes() + dirty_.bytes() + group_bounds_.bytes() +
                        group_dirty_.bytes();
  refit_dirty(ctx, g);
}

void CullIndex::refit_dirty(Context& ctx, const GaussianBuffers& g) {
  cl_kernel k = ctx.impl().kernel("cull.cl", "cull_refit");
  set_kernel_args(k, g.means->mem(), g.log_scales->mem(), perm_.mem(), cl_uint(n_), cl_uint(kCullCellSize),
                  cl_uint(cells_), min_tolerance_, dirty_.mem(), bounds_.mem(), cl_uint(kCullGroupCells),
                  group_dirty_.mem());
  const size_t global = cells_;
  enqueue_kernel(ctx.compute_queue(), k, "cull_refit", 1, &global, nullptr);
  cl_kernel kg = ctx.impl().kernel("cull.cl", "cull_group_refit");
  set_kernel_args(kg, bounds_.mem(), cl_uint(cells_), cl_uint(kCullGroupCells), cl_uint(groups_), group_dirty_.mem(),
                  group_bounds_.mem());
  const size_t groups_global = groups_;
  enqueue_kernel(ctx.compute_queue(), kg, "cull_group_refit", 1, &groups_global, nullptr);
}

bool CullIndex::refits_next(const GaussianBuffers& g) const {
  return same_model(g) && refits_since_build_ + 1 < kRebuildEvery;
}

std::optional<CellCheck> CullIndex::moved_rows_check(const GaussianBuffers& g) {
  if (!enabled_ || !built_ || !refits_next(g)) return std::nullopt;
  return CellCheck{&cell_of_, &bounds_, &dirty_};
}

void CullIndex::geometry_moved(Context& ctx, const GaussianBuffers& g, bool checked) {
  if (!enabled_ || !built_) return;
  if (!refits_next(g)) {
    built_ = false;  // the next cull rebuilds
    return;
  }
  if (!checked) {
    cl_kernel k = ctx.impl().kernel("cull.cl", "cull_check");
    set_kernel_args(k, g.means->mem(), g.log_scales->mem(), cell_of_.mem(), cl_uint(n_), bounds_.mem(), dirty_.mem());
    const size_t global = n_;
    enqueue_kernel(ctx.compute_queue(), k, "cull_check", 1, &global, nullptr);
  }
  refit_dirty(ctx, g);
  ++refits_since_build_;
  ++stats_.refits;
}

const Buffer& CullIndex::test_cells(Context& ctx, const Sides& sides) {
  const Buffer& group_flags = sized(scratch_.group_flags, ctx, "culling", size_t(groups_) * sizeof(uint32_t));
  cl_kernel kq = ctx.impl().kernel("cull.cl", "cull_groups");
  set_kernel_args(kq, group_bounds_.mem(), cl_uint(groups_), sides.centre, sides.a, sides.b, sides.c,
                  group_flags.mem());
  const size_t groups_global = groups_;
  enqueue_kernel(ctx.compute_queue(), kq, "cull_groups", 1, &groups_global, nullptr);
  const Buffer& flags = sized(scratch_.cell_flags, ctx, "culling", size_t(cells_) * sizeof(uint32_t));
  cl_kernel kc = ctx.impl().kernel("cull.cl", "cull_cells");
  set_kernel_args(kc, bounds_.mem(), cl_uint(cells_), sides.centre, sides.a, sides.b, sides.c, group_flags.mem(),
                  cl_uint(kCullGroupCells), flags.mem());
  const size_t global = cells_;
  enqueue_kernel(ctx.compute_queue(), kc, "cull_cells", 1, &global, nullptr);
  return flags;
}

std::vector<uint32_t> CullIndex::cell_flags(Context& ctx, const Camera& cam, const ProjectParams& params,
                                            const PixelRect& window) {
  Sides sides;
  if (!built_ || !view_sides(cam, params, window.empty() ? whole_view(cam) : window, sides))
    throw Error("cull index: no index or no sides for this view");
  return test_cells(ctx, sides).download<uint32_t>(cells_);
}

VisibleSet CullIndex::cull(Context& ctx, const GaussianBuffers& g, const Camera& cam, const ProjectParams& params,
                           const PixelRect& window) {
  const PixelRect w = window.empty() ? whole_view(cam) : window;
  Sides sides;
  if (!enabled_ || g.n == 0 || !view_sides(cam, params, w, sides)) return cull_visible(ctx, g, cam, params, window);
  check_window(w, cam);
  if (!same_model(g)) {
    try {
      build(ctx, g);
    } catch (const OutOfDeviceMemory&) {  // the device budget refuses the index: the brute force, as before
      release();
      return cull_visible(ctx, g, cam, params, window);
    }
  }
  ++stats_.culls;

  // 1. The cells that may hold a visible Gaussian, compacted into a list.
  const Buffer& cell_flags = test_cells(ctx, sides);
  const size_t cells_global = cells_;
  Buffer& cell_offsets = sized(scratch_.cell_offsets, ctx, "culling", (size_t(cells_) + 1) * sizeof(uint32_t));
  exclusive_scan(ctx, cell_flags, cell_offsets, cells_);
  uint32_t candidates = 0;
  cell_offsets.read(&candidates, sizeof(uint32_t), size_t(cells_) * sizeof(uint32_t));
  stats_.candidate_cells = candidates;

  // 2. The exact rule on their Gaussians sets bits of a visibility bitmap.
  const uint32_t words = (g.n + 31) / 32;
  Buffer& bits = sized(scratch_.bits, ctx, "culling", size_t(words) * sizeof(uint32_t));
  bits.fill_zero();
  // The visible candidates' projections, kept for the render (VisibleSet::projected).
  Buffer projections(ctx, "culling", std::max<size_t>(size_t(candidates) * kCullCellSize, 1) * 8 * sizeof(float));
  if (candidates > 0) {
    const Buffer& cells = sized(scratch_.cells, ctx, "culling", size_t(cells_) * sizeof(uint32_t));  // room for every cell
    cl_kernel kl = ctx.impl().kernel("gather.cl", "compact_ids");
    set_kernel_args(kl, cell_flags.mem(), cell_offsets.mem(), cl_uint(cells_), cells.mem());
    enqueue_kernel(ctx.compute_queue(), kl, "compact_ids", 1, &cells_global, nullptr);
    const int lanes = gaussian_lanes(ctx);
    cl_kernel ke = ctx.impl().kernel("cull.cl", "cull_exact", lanes_option(lanes));
    set_kernel_args(ke, g.means->mem(), g.quats->mem(), g.log_scales->mem(), cl_uint(g.n), viewmat_arg(cam),
                    intrinsics_arg(cam), cl_int(cam.width), cl_int(cam.height), params.eps2d, params.near_plane,
                    params.far_plane, rect_arg(w), perm_.mem(), cells.mem(), cl_uint(candidates),
                    cl_uint(kCullCellSize), bounds_.mem(), sides.centre, sides.a, sides.b, sides.c, bits.mem(),
                    projections.mem());
    enqueue_lanes(ctx, ke, "cull_exact", size_t(candidates) * kCullCellSize, lanes);
  }

  // 3. The bitmap, compacted: ids ascending, and the slot map.
  const Buffer& counts = sized(scratch_.word_counts, ctx, "culling", size_t(words) * sizeof(uint32_t));
  cl_kernel kw = ctx.impl().kernel("cull.cl", "cull_word_counts");
  set_kernel_args(kw, bits.mem(), cl_uint(words), counts.mem());
  const size_t words_global = words;
  enqueue_kernel(ctx.compute_queue(), kw, "cull_word_counts", 1, &words_global, nullptr);
  Buffer& offsets = sized(scratch_.word_offsets, ctx, "culling", (size_t(words) + 1) * sizeof(uint32_t));
  exclusive_scan(ctx, counts, offsets, words);
  VisibleSet set;
  offsets.read(&set.count, sizeof(uint32_t), size_t(words) * sizeof(uint32_t));
  set.ids = Buffer(ctx, "visible ids", size_t(set.count) * sizeof(uint32_t));
  set.projected = Buffer(ctx, "visible projection", size_t(set.count) * 8 * sizeof(float));
  if (set.count > 0) {
    cl_kernel kp = ctx.impl().kernel("cull.cl", "cull_projection");
    set_kernel_args(kp, perm_.mem(), scratch_.cells.mem(), cl_uint(candidates), cl_uint(kCullCellSize), cl_uint(g.n),
                    bits.mem(), offsets.mem(), projections.mem(), set.projected.mem());
    const size_t projection_global = size_t(candidates) * kCullCellSize;
    enqueue_kernel(ctx.compute_queue(), kp, "cull_projection", 1, &projection_global, nullptr);
  }
  // The slot map holds -1 but at the visible ids: a recycled one has its previous set's slots reset, a
  // fresh one is filled; cull_emit then writes only the slots of this view's visible Gaussians.
  if (spare_slots_.bytes() == size_t(g.n) * sizeof(int32_t)) {
    set.slots = std::move(spare_slots_);
    ++stats_.recycled_slot_maps;
    if (spare_count_ > 0) {
      cl_kernel ku = ctx.impl().kernel("cull.cl", "cull_unslot");
      set_kernel_args(ku, spare_ids_.mem(), cl_uint(spare_count_), set.slots.mem());
      const size_t unslot_global = spare_count_;
      enqueue_kernel(ctx.compute_queue(), ku, "cull_unslot", 1, &unslot_global, nullptr);
    }
  } else {
    set.slots = Buffer(ctx, "visible ids", size_t(g.n) * sizeof(int32_t));
    set.slots.fill_u32(0xffffffffu);
  }
  cl_kernel km = ctx.impl().kernel("cull.cl", "cull_emit");
  set_kernel_args(km, bits.mem(), offsets.mem(), cl_uint(words), set.ids.mem(), set.slots.mem());
  enqueue_kernel(ctx.compute_queue(), km, "cull_emit", 1, &words_global, nullptr);
  set.host = set.ids.download<uint32_t>(set.count);
  spare_ids_ = Buffer();  // read by cull_unslot above, which the download waited for
  spare_count_ = 0;
  return set;
}

void CullIndex::recycle(VisibleSet&& used) noexcept {
  if (built_ && used.slots.bytes() > 0 && used.slots.bytes() == size_t(n_) * sizeof(int32_t)) {
    spare_slots_ = std::move(used.slots);
    spare_ids_ = std::move(used.ids);
    spare_count_ = used.count;
  }
  used = VisibleSet();
}

}  // namespace gss
