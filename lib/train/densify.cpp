#include "train/densify.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "gsscale/errors.h"
#include "render/scan.h"

namespace gss {
namespace {

// Row counts are scanned in uint32 and a refine at most doubles the model.
constexpr uint32_t kMaxGaussians = 0x7fffffffu;

void check_rows(const Buffer& b, const char* what, size_t rows, size_t row_bytes) {
  if (b.bytes() < rows * row_bytes)
    throw Error(std::string("densify: ") + what + " holds " + std::to_string(b.bytes()) + " bytes, need " +
                std::to_string(rows * row_bytes) + " for " + std::to_string(rows) + " Gaussians");
}

struct Plan {      // the classify + scan result for one refine
  Buffer codes;    // [N] DENSIFY_* bits
  Buffer offsets;  // [N + 1] first output row of each Gaussian; offsets[N] = M
  uint32_t cloned = 0, split = 0, m = 0;
};

// Which grow candidates a refine admits (the kernel's grow_key_min / grow_tie_last): all by default.
struct GrowLimit {
  uint32_t key_min = 0, tie_last = 0xffffffffu;
};
constexpr uint32_t kNoKey = 0xffffffffu;  // DENSIFY_NO_KEY

// The rule admitting exactly the `budget` candidates with the largest keys (float bits of the mean 2D
// gradient), ties broken by the lower index, given fewer than all candidates fit. keys [N]: kNoKey for
// Gaussians that are no candidate.
GrowLimit grow_limit(const std::vector<uint32_t>& keys, uint64_t budget) {
  if (budget == 0) return GrowLimit{kNoKey, 0};  // no candidate key reaches kNoKey: nothing grows
  std::vector<uint32_t> cand;
  for (const uint32_t k : keys)
    if (k != kNoKey) cand.push_back(k);
  if (cand.size() <= budget) return GrowLimit{};
  std::nth_element(cand.begin(), cand.begin() + std::ptrdiff_t(budget - 1), cand.end(), std::greater<uint32_t>());
  const uint32_t threshold = cand[budget - 1];
  const uint64_t above = uint64_t(std::count_if(cand.begin(), cand.end(), [&](uint32_t k) { return k > threshold; }));
  uint64_t ties = budget - above;  // >= 1: the threshold itself is among the admitted
  GrowLimit lim{threshold, 0};
  for (size_t g = 0; g < keys.size(); ++g)
    if (keys[g] == threshold && --ties == 0) {
      lim.tie_last = uint32_t(g);
      break;
    }
  return lim;
}

Plan classify(Context& ctx, TrainableScene& s, bool prune_big, bool screen_rules, float scene_scale,
              const DensifyConfig& c, const GrowLimit& limit, Buffer* grow_keys) {
  const uint32_t n = s.size();
  Plan p;
  p.codes = Buffer(ctx, "densify scratch", size_t(n) * sizeof(uint32_t));
  Buffer counts(ctx, "densify scratch", size_t(n) * sizeof(uint32_t));
  p.offsets = Buffer(ctx, "densify scratch", (size_t(n) + 1) * sizeof(uint32_t));
  Buffer tally(ctx, "densify scratch", 3 * sizeof(uint32_t));
  tally.fill_zero();

  cl_kernel k = ctx.impl().kernel("densify.cl", "densify_classify");
  set_kernel_args(k, s.grad2d_sum.mem(), s.grad2d_count.mem(), s.params.log_scales.mem(), s.params.opacity_logits.mem(),
                  cl_uint(n), c.grow_grad2d, c.grow_scale3d * scene_scale, c.prune_opacity,
                  c.prune_scale3d * scene_scale, cl_uint(prune_big ? 1 : 0), s.screen_size_max.mem(), c.prune_scale2d,
                  cl_uint(screen_rules ? 1 : 0), c.grow_scale2d, cl_uint(limit.key_min),
                  cl_uint(limit.tie_last), grow_keys ? grow_keys->mem() : cl_mem(nullptr), p.codes.mem(), counts.mem(),
                  tally.mem());
  const size_t global = n;
  enqueue_kernel(ctx.compute_queue(), k, "densify_classify", 1, &global, nullptr);
  exclusive_scan(ctx, counts, p.offsets, n);

  // The new count joins the two tallies so one 12-byte read is the only transfer to the host.
  GSS_CL_CHECK(clEnqueueCopyBuffer(ctx.compute_queue(), p.offsets.mem(), tally.mem(), size_t(n) * sizeof(uint32_t),
                                   2 * sizeof(uint32_t), sizeof(uint32_t), 0, nullptr, nullptr));
  uint32_t host[3] = {0, 0, 0};
  tally.read(host, sizeof(host));
  p.cloned = host[0];
  p.split = host[1];
  p.m = host[2];
  return p;
}

// New buffer of M rows of w floats under the same ledger owner, filled by the generic scatter.
Buffer scatter(Context& ctx, const Plan& p, uint32_t n, const Buffer& src, uint32_t w, bool zero_new) {
  Buffer dst(ctx, src.owner(), size_t(p.m) * w * sizeof(float));
  if (p.m == 0 || w == 0) return dst;
  cl_kernel k = ctx.impl().kernel("densify.cl", "densify_scatter");
  set_kernel_args(k, src.mem(), p.codes.mem(), p.offsets.mem(), cl_uint(n), cl_uint(w), cl_uint(zero_new ? 1 : 0),
                  dst.mem());
  const size_t global = n;
  enqueue_kernel(ctx.compute_queue(), k, "densify_scatter", 1, &global, nullptr);
  return dst;
}

// Replaces param and moments one buffer at a time, so the ledger peak is the model plus one buffer, not
// two models. (A released cl_mem lives on until the in-order queue's kernels that read it are done.)
void rebuild_moments(Context& ctx, const Plan& p, uint32_t n, AdamState& a, uint32_t w) {
  a.exp_avg = scatter(ctx, p, n, a.exp_avg, w, true);
  a.exp_avg_sq = scatter(ctx, p, n, a.exp_avg_sq, w, true);
}

// grow = false: the late prune (no candidate is admitted, only the prune rules run).
void refine(Context& ctx, TrainableScene& s, int step, bool grow, float scene_scale, const DensifyConfig& c,
            uint32_t seed, const HostAppearanceHooks* host, DensifyReport& report) {
  const uint32_t n = s.size();
  if (n == 0) return;  // nothing to grow or prune; the statistics are empty already
  const bool prune_big = step > c.reset_every;
  const bool screen_rules = step < c.refine_scale2d_stop;
  const bool capped = grow && c.max_gaussians > 0;
  Buffer grow_keys;
  if (capped) grow_keys = Buffer(ctx, "densify scratch", size_t(n) * sizeof(uint32_t));
  Plan p = classify(ctx, s, prune_big, screen_rules, scene_scale, c, grow ? GrowLimit{} : GrowLimit{kNoKey, 0},
                    capped ? &grow_keys : nullptr);
  if (capped) {
    // Each clone or split adds one row: over the cap, classify again admitting only the best candidates.
    const uint64_t budget = c.max_gaussians > n ? uint64_t(c.max_gaussians) - n : 0;
    if (uint64_t(p.cloned) + p.split > budget) {
      const GrowLimit limit = grow_limit(grow_keys.download<uint32_t>(n), budget);
      p = Plan{};
      p = classify(ctx, s, prune_big, screen_rules, scene_scale, c, limit, nullptr);
    }
    grow_keys = Buffer();
  }
  const uint32_t K3 = uint32_t(3 * s.params.K());

  SceneBuffers& d = s.params;
  if (host) {
    // The plan crosses to the host (8 B per Gaussian), which rebuilds the appearance rows there.
    host->refine(p.codes.download<uint32_t>(n), p.offsets.download<uint32_t>(size_t(n) + 1), p.m);
    d.opacity_logits = Buffer();
  } else {
    rebuild_moments(ctx, p, n, s.opacity_adam, 1);
    rebuild_moments(ctx, p, n, s.sh_adam, K3);
    d.opacity_logits = scatter(ctx, p, n, d.opacity_logits, 1, false);
    d.sh_coeffs = scatter(ctx, p, n, d.sh_coeffs, K3, false);
  }
  rebuild_moments(ctx, p, n, s.quats_adam, 4);
  rebuild_moments(ctx, p, n, s.log_scales_adam, 3);
  rebuild_moments(ctx, p, n, s.means_adam, 3);

  // The split children's geometry is computed from the old mean, quaternion and log-scale, so those three
  // are swapped in only after the children are written.
  Buffer means = scatter(ctx, p, n, d.means, 3, false);
  Buffer log_scales = scatter(ctx, p, n, d.log_scales, 3, false);
  if (p.split > 0 && p.m > 0) {
    cl_kernel k = ctx.impl().kernel("densify.cl", "densify_split_children");
    set_kernel_args(k, d.means.mem(), d.quats.mem(), d.log_scales.mem(), p.codes.mem(), p.offsets.mem(), cl_uint(n),
                    cl_uint(seed), cl_uint(step), means.mem(), log_scales.mem());
    const size_t global = n;
    enqueue_kernel(ctx.compute_queue(), k, "densify_split_children", 1, &global, nullptr);
  }
  d.means = std::move(means);
  d.log_scales = std::move(log_scales);
  d.quats = scatter(ctx, p, n, d.quats, 4, false);
  d.n = p.m;

  // Statistics restart after every refine (gsplat zeroes them), so the new ones are fresh zeros.
  s.grad2d_sum = Buffer(ctx, s.grad2d_sum.owner(), size_t(p.m) * sizeof(float));
  s.grad2d_count = Buffer(ctx, s.grad2d_count.owner(), size_t(p.m) * sizeof(uint32_t));
  s.screen_size_max = Buffer(ctx, s.screen_size_max.owner(), size_t(p.m) * sizeof(float));
  s.grad2d_sum.fill_zero();
  s.grad2d_count.fill_zero();
  s.screen_size_max.fill_zero();

  report.cloned = p.cloned;
  report.split = p.split;
  report.after = p.m;
  report.pruned = n + p.cloned + p.split - p.m;
}

void reset_opacity(Context& ctx, TrainableScene& s, float max_logit) {
  const uint32_t n = s.size();
  if (n == 0) return;
  cl_kernel k = ctx.impl().kernel("densify.cl", "densify_reset_opacity");
  set_kernel_args(k, s.params.opacity_logits.mem(), s.opacity_adam.exp_avg.mem(), s.opacity_adam.exp_avg_sq.mem(),
                  cl_uint(n), max_logit);
  const size_t global = n;
  enqueue_kernel(ctx.compute_queue(), k, "densify_reset_opacity", 1, &global, nullptr);
}

}  // namespace

void accumulate_grad_stats(Context& ctx, TrainableScene& s, const Buffer& v_means2d, const Buffer& radii, int width,
                           int height) {
  const uint32_t n = s.size();
  if (n == 0) return;
  check_rows(v_means2d, "v_means2d", n, 2 * sizeof(float));
  check_rows(radii, "radii", n, 2 * sizeof(int32_t));
  check_rows(s.grad2d_sum, "grad2d_sum", n, sizeof(float));
  check_rows(s.grad2d_count, "grad2d_count", n, sizeof(uint32_t));
  check_rows(s.screen_size_max, "screen_size_max", n, sizeof(float));
  cl_kernel k = ctx.impl().kernel("densify.cl", "densify_accumulate");
  set_kernel_args(k, v_means2d.mem(), radii.mem(), cl_uint(n), 0.5f * float(width), 0.5f * float(height),
                  float(std::max(width, height)), s.grad2d_sum.mem(), s.grad2d_count.mem(), s.screen_size_max.mem());
  const size_t global = n;
  enqueue_kernel(ctx.compute_queue(), k, "densify_accumulate", 1, &global, nullptr);
}

void accumulate_grad_stats_subset(Context& ctx, TrainableScene& s, const Buffer& v_means2d, const Buffer& radii,
                                  const Buffer& ids, uint32_t m, int width, int height) {
  if (m == 0) return;
  check_rows(v_means2d, "v_means2d", m, 2 * sizeof(float));
  check_rows(radii, "radii", m, 2 * sizeof(int32_t));
  check_rows(ids, "ids", m, sizeof(uint32_t));
  cl_kernel k = ctx.impl().kernel("densify.cl", "densify_accumulate_subset");
  set_kernel_args(k, v_means2d.mem(), radii.mem(), ids.mem(), cl_uint(m), 0.5f * float(width), 0.5f * float(height),
                  float(std::max(width, height)), s.grad2d_sum.mem(), s.grad2d_count.mem(), s.screen_size_max.mem());
  const size_t global = m;
  enqueue_kernel(ctx.compute_queue(), k, "densify_accumulate_subset", 1, &global, nullptr);
}

namespace {

bool on_refine_beat(int step, const DensifyConfig& c) {
  return c.refine_every > 0 && step > c.refine_start && step % c.refine_every == 0;
}

// Before refine_stop. gsplat's pause_refine_after_reset: no refine in the first pause_after_reset steps
// after a reset, so the reset Gaussians are seen again before they are judged.
bool refine_due(int step, const DensifyConfig& c) {
  const bool paused = c.reset_every > 0 && step % c.reset_every < c.pause_after_reset;
  return on_refine_beat(step, c) && !paused;
}

bool late_prune_due(int step, const DensifyConfig& c) {
  return c.late_prune && step >= c.refine_stop && on_refine_beat(step, c);
}

}  // namespace

bool densify_due(int step, const DensifyConfig& c) {
  if (step >= c.refine_stop) return late_prune_due(step, c);
  const bool reset = c.reset_every > 0 && step % c.reset_every == 0;
  return refine_due(step, c) || reset;
}

float opacity_reset_logit(const DensifyConfig& c) {
  // The cap is the logit of the opacity ceiling 2 * prune_opacity, computed once in double.
  const double v = 2.f * c.prune_opacity;
  return float(std::log(v / (1.0 - v)));
}

DensifyReport densify_step(Context& ctx, TrainableScene& s, int step, float scene_scale, const DensifyConfig& c,
                           uint32_t seed, const HostAppearanceHooks* host) {
  if (step < 1) throw Error("densify_step: step counts completed steps and starts at 1, got " + std::to_string(step));
  if (!(scene_scale > 0.f) || !std::isfinite(scene_scale))
    throw Error("densify_step: scene scale must be positive and finite, got " + std::to_string(scene_scale));
  if (s.size() > kMaxGaussians)
    throw Error("densify_step: " + std::to_string(s.size()) + " Gaussians exceed the 2^31 - 1 supported");
  DensifyReport report;
  report.before = report.after = s.size();
  if (!densify_due(step, c)) return report;
  if (late_prune_due(step, c)) {
    refine(ctx, s, step, false, scene_scale, c, seed, host, report);
    return report;
  }
  const bool do_refine = refine_due(step, c);
  const bool do_reset = c.reset_every > 0 && step % c.reset_every == 0;
  if (do_refine) refine(ctx, s, step, true, scene_scale, c, seed, host, report);
  if (do_reset) {
    if (host) host->reset_opacity(opacity_reset_logit(c));
    else reset_opacity(ctx, s, opacity_reset_logit(c));
  }
  return report;
}

Buffer densify_split_normals(Context& ctx, uint32_t n, int step, uint32_t seed) {
  Buffer out(ctx, "test", size_t(n) * 6 * sizeof(float));
  if (n == 0) return out;
  cl_kernel k = ctx.impl().kernel("densify.cl", "densify_normals");
  set_kernel_args(k, cl_uint(n), cl_uint(seed), cl_uint(step), out.mem());
  const size_t global = n;
  enqueue_kernel(ctx.compute_queue(), k, "densify_normals", 1, &global, nullptr);
  return out;
}

}  // namespace gss
