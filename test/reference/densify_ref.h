// Float64 reference of gsplat 1.5's DefaultStrategy refinement (absgrad off, revised opacity off, its
// screen-size prune but not its screen-size split), written after gsplat's own sequence: duplicate (clones appended at the end), split
// (kept rows first, children at the end), prune, then zero the statistics. Each row carries where it came
// from, and the result is finally put into gsscale's documented order (per original Gaussian: itself or
// its two children, then its clone), which is a permutation of gsplat's.
#pragma once
#include <cstddef>
#include <cstdint>
#include <vector>

namespace gss::ref {

struct DensifyTensor {  // one parameter with its Adam moments, `width` values per Gaussian
  explicit DensifyTensor(int w = 1) : width(w) {}
  int width;
  std::vector<double> param, exp_avg, exp_avg_sq;
};

struct DensifyModel {
  DensifyTensor means{3}, quats{4}, log_scales{3}, opacity{1}, sh{3};  // sh width 3K
  std::vector<double> grad2d_sum;                                      // [N]
  std::vector<uint32_t> grad2d_count;                                  // [N]
  std::vector<double> screen_size_max;                                 // [N] max radius / max(W, H)
  size_t size() const { return opacity.param.size(); }
};

struct DensifyRule {
  double grow_grad2d = 2e-4, grow_scale3d = 0.01, prune_opacity = 0.005, prune_scale3d = 0.1;
  double scene_scale = 1.0;
  bool prune_big = false;  // prune by 3D scale too (gsplat: step > reset_every)
  // The screen-size rules (gsplat: step < refine_scale2d_stop_iter): with prune_big, prune by screen size;
  // a candidate wider than grow_scale2d splits instead of cloning (nerfstudio's form).
  bool screen_rules = false;
  double prune_scale2d = 0.15, grow_scale2d = 0.05;
  // --max-gaussians (0 = none): at most max(0, cap - N) candidates grow, those with the largest mean
  // 2D gradient, ties broken by the lower index.
  size_t max_gaussians = 0;
};

struct DensifyCounts {
  size_t cloned = 0, split = 0, pruned = 0;
};

// grad2d_sum += |v * (W/2, H/2)|, count += 1, screen_size_max = max(it, max radius / max(W, H)) where
// both radii > 0. v_means2d [N, 2], radii [N, 2].
void accumulate_grad_stats(DensifyModel& m, const std::vector<double>& v_means2d, const std::vector<int>& radii,
                           int width, int height);

// Grow then prune, statistics zeroed. normals [N, 2, 3]: the N(0, I) samples of Gaussian g's children.
DensifyCounts refine(DensifyModel& m, const DensifyRule& rule, const std::vector<double>& normals);

// opacity logit <- logit(min(sigmoid(l), value)); the opacity's moments zeroed.
void reset_opacity(DensifyModel& m, double value);

}  // namespace gss::ref
