// Adaptive density control on the device (cl/densify.cl): gsplat 1.5's DefaultStrategy with absgrad off,
// revised opacity off, its screen-size prune (off by default, as in gsplat) and no screen-size split.
//
// Step numbering. `step` is the number of completed training steps, 1-based: after the first
// optimizer step it is 1. gsplat passes its 0-based loop index, so our `step` is gsplat's step + 1 and the
// schedule below is the one of the Inria code (1-based iterations), shifted by one from gsplat's.
//   refine  (grow, then prune, then zero the statistics) when refine_start < step < refine_stop and
//           step % refine_every == 0;
//   prune also drops Gaussians whose max scale exceeds prune_scale3d * scene_scale when step > reset_every,
//           and then, while step < refine_scale2d_stop, those whose screen size (largest pixel radius over the
//           larger image side, in any view since the last refine) exceeds prune_scale2d;
//   reset   the opacity (to at most 2 * prune_opacity, Adam moments of the opacity zeroed) when
//           step % reset_every == 0 and step < refine_stop (gsplat and Inria both stop resetting with
//           the refinement); in a step that does both, refine comes first;
//   late prune (late_prune, not in gsplat): from refine_stop on, every refine_every steps, the prune rules
//           alone (nothing grows, no reset), so a Gaussian that grows too big or transparent after the
//           refinement stops is still removed.
//
// Refine, per Gaussian g with avg = grad2d_sum / max(grad2d_count, 1) and scale = max_axis exp(log_scale):
//   high = avg > grow_grad2d, small = scale <= grow_scale3d * scene_scale;
//   clone (high & small): g stays and an exact copy with zero Adam moments is appended after it;
//   split (high & !small): g is replaced by two children, mean + R(q/|q|) (s * n_k) with n_k ~ N(0, I)
//     (a counter-based hash of (seed, step, g, k, axis) plus Box-Muller, drawn on the device), log-scale
//     log(s / 1.6), quaternion, opacity and SH copied, zero Adam moments;
//   then prune the grown set: sigmoid(opacity_logit) < prune_opacity, or (step > reset_every) max scale
//     > prune_scale3d * scene_scale, so children are pruned on their own (reduced) scale.
// Output order: for each original Gaussian in index order, [g itself, or its two children], then its
// clone, with pruned rows left out. (gsplat's order differs, a permutation: it appends clones and moves
// split children to the end.) The new buffers replace those of the scene under the same ledger owners;
// gradient statistics come back zeroed. Only three integers (clones, splits, new count) are read back.
// Bit-deterministic: integer scans and atomics, one writer per output value.
#pragma once
#include <cstdint>
#include <functional>
#include <vector>

#include "gsscale/train_config.h"
#include "gsscale/train_stats.h"
#include "runtime/buffer.h"
#include "runtime/context.h"
#include "train/model.h"

namespace gss {

// After each backward pass: for each Gaussian visible in the view (both radii > 0),
// grad2d_sum[g] += |(v_means2d[g].x * W/2, v_means2d[g].y * H/2)|, grad2d_count[g] += 1 and
// screen_size_max[g] = max(screen_size_max[g], max(radii[g]) / max(W, H)).
// v_means2d [N, 2] float (gradient on the pixel-space 2D mean), radii [N, 2] int. Enqueued, not waited for.
// gsplat stops collecting at refine_stop; collecting later is harmless (nothing reads the statistics).
void accumulate_grad_stats(Context& ctx, TrainableScene& scene, const Buffer& v_means2d, const Buffer& radii, int width,
                           int height);

// The same from a visible subset: row j of v_means2d [M, 2] and radii [M, 2] belongs to Gaussian ids[j].
void accumulate_grad_stats_subset(Context& ctx, TrainableScene& scene, const Buffer& v_means2d, const Buffer& radii,
                                  const Buffer& ids, uint32_t m, int width, int height);

// The whole post-backward strategy for `step` (see the top of this file); a no-op (buffers untouched)
// outside the refine and reset steps. scene_scale > 0. Throws gss::Error for step < 1, a non-positive
// scene scale, or more than 2^31 - 1 Gaussians.
// Whether densify_step(step) refines or resets anything (the schedule above), so a caller whose model is
// split between host and device can skip bringing it together on the other steps.
bool densify_due(int step, const DensifyConfig& config);

// gsscale mode: the appearance (opacity logits, SH and their Adam moments) lives in host memory. The scene
// then holds only the opacity logits on the device, for the classification (its SH and appearance moments
// are empty), and the refine's plan and the opacity reset go to these hooks, which rebuild the host rows
// the way the device scatter would (codes [N] DENSIFY_* bits, offsets [N + 1], m rows after the refine).
struct HostAppearanceHooks {
  std::function<void(const std::vector<uint32_t>& codes, const std::vector<uint32_t>& offsets, uint32_t m)> refine;
  std::function<void(float max_logit)> reset_opacity;
};

DensifyReport densify_step(Context& ctx, TrainableScene& scene, int step, float scene_scale,
                           const DensifyConfig& config, uint32_t seed, const HostAppearanceHooks* host = nullptr);

// The logit the opacity reset clamps to: logit(2 * prune_opacity), in double, rounded once.
float opacity_reset_logit(const DensifyConfig& config);

// For tests: the standard normals a split at (seed, step) draws, [N, 2, 3] (Gaussian, child, axis).
Buffer densify_split_normals(Context& ctx, uint32_t n, int step, uint32_t seed);

}  // namespace gss
