// gss::TrainConfig: the settings of one training run (the gsplat/Inria recipe), with the
// densification schedule (gss::DensifyConfig) and the offload mode and its host optimizer settings.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "gsscale/export.h"

namespace gss {

// Adaptive density control: gsplat 1.5's DefaultStrategy (absgrad off, revised opacity off, no 2D-scale
// rules). Steps count completed optimizer steps, 1-based; the schedule is in the library's densify.h.
// The step counts are the 30000-step recipe's; gss::recipe_schedule fits them to a shorter run.
struct DensifyConfig {
  int refine_start = 500, refine_stop = 15000, refine_every = 100, reset_every = 3000;
  float grow_grad2d = 2e-4f, grow_scale3d = 0.01f, prune_opacity = 0.005f, prune_scale3d = 0.1f;
  // The screen-size rules, before step refine_scale2d_stop (0 = off, gsplat's default; Inria prunes by
  // screen size throughout, nerfstudio until 4000): a Gaussian whose pixel radius exceeded prune_scale2d x
  // the larger image side in a view since the last refine is pruned (with the too-big prune, after the
  // first reset), and a grow candidate wider than grow_scale2d is split, not cloned.
  float prune_scale2d = 0.15f, grow_scale2d = 0.05f;
  int refine_scale2d_stop = 0;
  // No refine in the first pause_after_reset steps after each opacity reset (gsplat's
  // pause_refine_after_reset; 0 = none, nerfstudio: training views + refine_every).
  int pause_after_reset = 0;
  // After refine_stop, keep running the prune rules (no growth, no reset) every refine_every steps to the
  // end of the run (not in gsplat, whose model is left alone then; off by default, docs/quality.md).
  bool late_prune = false;
  // Cap on the model size (--max-gaussians), 0 = none. A refine of N Gaussians grows at most
  // max(0, max_gaussians - N) of its candidates (each clone or split adds one row, before pruning), those
  // with the largest mean 2D gradient, ties broken by the lower index. So a refine never takes the model
  // past the cap (nor, when it is above it already, e.g. from the initial points, any larger).
  uint32_t max_gaussians = 0;
};

// gsscale mode's host Adam: dense (every row every step), exact (rows without a gradient are skipped and
// caught up exactly when next touched) or approx (the GS-Scale paper's closed form, which ignores eps).
enum class DeferredMode { dense, exact, approx };

// Storage of the host appearance's Adam moments: fp32, or 16-bit fp16 (m and sqrt(v) scaled by 2^22) /
// bf16; the arithmetic stays fp32 (docs/numerics.md).
enum class HostPrecision { fp32, fp16, bf16 };

struct TrainConfig {
  std::string data_dir;    // a COLMAP, Blender or nerfstudio capture (gsscale/dataset.h)
  std::string images_dir;  // COLMAP: default data_dir/images
  std::string out_dir;
  int iterations = 30000;
  int test_every = 8;  // every n-th image by sorted name is held out; 0 = none (Blender: the files' split)
  int downscale = 1;
  bool undistort = false;  // undistort SIMPLE_RADIAL / RADIAL / OPENCV cameras on load (else they are refused)
  int sh_degree = 3;
  int sh_degree_interval = 1000;  // the active degree grows by one every this many steps
  float ssim_lambda = 0.2f;
  uint32_t seed = 42;
  int save_every = 0;  // also write ply/step_<N>.ply and a checkpoint every this many steps; 0 = only at the end
  // A random background colour every step: the render is composited over it, and so is the target where
  // the images have alpha (the dataset then keeps it), so a Gaussian can no longer hide against the
  // background (evaluation stays over `background`).
  bool random_background = false;
  // Coarse to fine (nerfstudio's splatfacto, OpenSplat): the first resolution_schedule steps train on the
  // images reduced by 2^num_downscales (area average, intrinsics scaled), the next ones by half that, and
  // so on down to full size. 0 = full size throughout (gsplat, Inria).
  int num_downscales = 0;
  int resolution_schedule = 3000;
  std::array<float, 3> background = {0.f, 0.f, 0.f};
  size_t image_cache_bytes = size_t(2) << 30;
  // Learning rates (gsplat defaults); the means' rate is scaled by the scene scale and decays
  // exponentially to means_lr_final_factor of itself at the last step.
  float means_lr = 1.6e-4f, means_lr_final_factor = 0.01f;
  float scales_lr = 5e-3f, quats_lr = 1e-3f, opacities_lr = 5e-2f;
  float sh0_lr = 2.5e-3f, shN_lr = 2.5e-3f / 20.f;
  float init_opacity = 0.1f;
  // A capture without initial points (Blender) starts from random_init_points Gaussians uniform in a cube
  // about the point the cameras look at, of half-size random_init_extent times their median distance to
  // it (1/3: Inria's [-1.3, 1.3]^3 for NeRF-synthetic), with uniform random colours, drawn from `seed`;
  // neighbour scales and init_opacity as for SfM points. random_init = true does so even when the capture
  // has points.
  bool random_init = false;
  uint32_t random_init_points = 100000;
  float random_init_extent = 1.0f / 3.0f;
  // The initial Gaussians get their ids in the Morton order of their means (train/spatial_order.h), so a
  // view's Gaussians are runs of nearby ids: the cull, the gather and the host Adam read memory in runs.
  // Only the order changes (and with it which random draw each Gaussian gets); false keeps the points' order.
  bool spatial_order = true;
  bool save_eval_images = false;  // evaluate() also writes OUT/eval/<view>.png: truth | render | error
  bool eval_lpips = true;         // evaluate() also computes LPIPS when its weights file exists (EvalOptions::lpips)
  std::string lpips_weights;      // that file; empty = gss::lpips_weights_path()
  DensifyConfig densify;
  // Where the model lives (docs/offload.md): none = everything on the device; gsscale = geometry on the device,
  // appearance and its Adam in host memory, only the visible rows per step.
  enum class Offload { none, baseline, gsscale } offload = Offload::none;
  bool forwarding = true;  // gsscale: overlap the host Adam with the next step
  // gsscale: OpenMP threads of the host Adam while it overlaps the device's work (forwarding). 0 = derived
  // from the cores: on a CPU device (PoCL), the cores its compute units leave free, at least 1; otherwise
  // every core (docs/offload.md, "Thread schedule"). The host Adam applied in the step (no forwarding) uses
  // every core. Thread counts do not change any bit.
  int host_threads = 0;
  // gsscale: run the overlapped host Adam at the lowest CPU priority (SCHED_IDLE) so that a CPU device's
  // threads preempt it: it fills the cores the device leaves idle.
  bool host_idle_priority = false;
  DeferredMode deferred = DeferredMode::exact;  // gsscale: host Adam mode (dense = --no-deferred)
  // gsscale: storage of the host appearance's Adam moments (fp16/bf16 halve their bytes; arithmetic stays
  // fp32; docs/numerics.md).
  HostPrecision host_precision = HostPrecision::fp32;
  // gsscale: a view that sees more than this fraction of the Gaussians is rendered in two balanced parts
  // (GS-Scale's mem_limit); 0 = never by count. A part the device budget refuses is split further.
  float split_threshold = 0.3f;
  uint64_t device_budget = 0;  // bytes of device memory the run may hold (the ledger's budget); 0 = no limit
  // train(): per-step start/end of every device command and host stage of the first timeline_steps steps,
  // written as JSON to timeline_path (empty = off); scripts/plot-timeline draws it.
  std::string timeline_path;
  int timeline_steps = 50;
  // A scale-out cell (gsscale/partition.h): train on these views only and start from these initial points
  // (DatasetOptions::view_subset and point_subset; empty = all), with this scene scale (> 0; 0 = the
  // cameras' extent), so that a cell's learning rate and densification thresholds are the whole capture's.
  std::vector<std::string> view_subset;
  std::vector<uint32_t> point_subset;
  float scene_scale = 0.f;
};

// The step counts of the recipe: when to refine, how often to reset the opacity (which also starts the
// too-big prune) and how fast the SH degree grows. The recipe's values are written for a 30000-step run.
struct Schedule {
  int refine_start = 500, refine_stop = 15000, refine_every = 100, reset_every = 3000;
  int sh_degree_interval = 1000;
};
constexpr int kRecipeIterations = 30000;

// The recipe's schedule fitted to a run of `iterations` steps, so that a short run goes through every rule
// of the long one (growth, an opacity reset and the too-big prune after it, every SH degree). At 30000
// steps or more: the recipe unchanged. Below, the run's phases keep their share and the recipe's time
// constants (how long a Gaussian needs to settle) are kept where they fit: refinement stops at half the run
// (15000 x iterations / 30000) and starts at 500, or a third of that stop if less; it runs every 100 steps,
// or (stop - start) / 10 if that gives fewer than 10 refines; the opacity resets every 3000 steps, or
// every two thirds of the refine stop if less (so at least one reset is followed by refines); the SH
// degree grows every 1000 steps, or every iterations / 6 if less (degree 3 by half the run). Scaling
// everything by iterations / 30000 instead was measured worse (docs/quality.md): refining every 10 steps
// grew 4.5x the Gaussians on the demo, and resetting every 700 steps cost statuette 0.9 dB at 7000 steps.
GSS_API Schedule recipe_schedule(int iterations);
// The schedule a config holds, and setting it.
GSS_API Schedule schedule_of(const TrainConfig& config);
GSS_API void set_schedule(TrainConfig& config, const Schedule& schedule);
// One line: "refine every 100 from 117 to 3500, opacity reset every 700 (too-big prune after it), SH degree
// +1 every 233".
GSS_API std::string describe(const Schedule& schedule);

}  // namespace gss
