// gss::Trainer: trains a COLMAP capture to a 3DGS model with the gsplat/Inria recipe (DESIGN.md §5).
// This is the device-resident mode (--offload none): parameters, Adam moments and gradient statistics all
// live on the OpenCL device; the host only picks views, uploads target images and reads loss values.
#pragma once
#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <fstream>
#include <map>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "train/checkpoint_files.h"
#include "train/dataset.h"
#include "optim/deferred_adam.h"
#include "train/densify.h"
#include "train/host_appearance.h"
#include "train/host_model.h"
#include "train/image_split.h"
#include "train/loss.h"
#include "train/model.h"
#include "gsscale/export.h"

namespace gss {

class StageTimer;

struct TrainConfig {
  std::string data_dir;    // COLMAP capture (sparse/0 or sparse, images/)
  std::string images_dir;  // default data_dir/images
  std::string out_dir;
  int iterations = 30000;
  int test_every = 8;  // every n-th image by sorted name is held out; 0 = none
  int downscale = 1;
  bool undistort = false;  // undistort SIMPLE_RADIAL / RADIAL / OPENCV cameras on load (else they are refused)
  int sh_degree = 3;
  int sh_degree_interval = 1000;  // the active degree grows by one every this many steps
  float ssim_lambda = 0.2f;
  uint32_t seed = 42;
  int save_every = 0;  // also write ply/step_<N>.ply and a checkpoint every this many steps; 0 = only at the end
  bool random_background = false;
  std::array<float, 3> background = {0.f, 0.f, 0.f};
  size_t image_cache_bytes = size_t(2) << 30;
  // Learning rates (gsplat defaults); the means' rate is scaled by the scene scale and decays
  // exponentially to means_lr_final_factor of itself at the last step.
  float means_lr = 1.6e-4f, means_lr_final_factor = 0.01f;
  float scales_lr = 5e-3f, quats_lr = 1e-3f, opacities_lr = 5e-2f;
  float sh0_lr = 2.5e-3f, shN_lr = 2.5e-3f / 20.f;
  float init_opacity = 0.1f;
  bool save_eval_images = false;  // evaluate() also writes OUT/eval/<view>.png: truth | render | error
  DensifyConfig densify;
  // Where the model lives (DESIGN.md §2): none = everything on the device; gsscale = geometry on the device,
  // appearance and its Adam in host memory, only the visible rows per step.
  enum class Offload { none, baseline, gsscale } offload = Offload::none;
  bool forwarding = true;                      // gsscale: overlap the host Adam with the next step
  DeferredMode deferred = DeferredMode::exact;  // gsscale: host Adam mode (dense = --no-deferred)
  // gsscale: storage of the host appearance's Adam moments (fp16/bf16 halve their bytes; arithmetic stays
  // fp32; optim/host_precision.h).
  HostPrecision host_precision = HostPrecision::fp32;
  // gsscale: a view that sees more than this fraction of the Gaussians is rendered in two balanced parts
  // (GS-Scale's mem_limit); 0 = never by count. A part the device budget refuses is split further.
  float split_threshold = 0.3f;
  uint64_t device_budget = 0;  // bytes of device memory the run may hold (the ledger's budget); 0 = no limit
  // train(): per-step start/end of every device command and host stage of the first timeline_steps steps,
  // written as JSON to timeline_path (empty = off); scripts/plot-timeline draws it.
  std::string timeline_path;
  int timeline_steps = 50;
  // Benchmarks only (gsscale-bench offload): per-stage wall times of step() (each stage waits for the
  // device, which serializes the pipeline) and the host Adam's time and bytes. Not owned; null = off.
  StageTimer* stage_timer = nullptr;
  HostAdamTraffic* host_adam_traffic = nullptr;
};

struct StepStats {
  int step = 0;  // steps completed
  double loss = 0, l1 = 0, ssim = 0;
  double psnr = 0;  // of the training view just rendered
  uint64_t device_bytes = 0;  // ledger: device bytes held after the step
  uint32_t gaussians = 0;
  uint32_t visible = 0;  // Gaussians the view sees (offload modes; all of them otherwise)
  uint32_t parts = 1;    // gsscale: parts the view was rendered in (image splitting)
  int sh_degree = 0;
  DensifyReport densify;
  double seconds = 0;  // wall time of this step
};

struct ViewMetrics {
  std::string name;
  double psnr = 0, ssim = 0;
};

struct EvalResult {
  int step = 0;
  double psnr = 0, ssim = 0;  // means over the test views
  std::vector<ViewMetrics> views;
  uint32_t gaussians = 0;
};

// What train() reports to its caller while it runs, and how the caller asks it to stop.
struct TrainCallbacks {
  std::function<void(const StepStats&)> on_step;
  std::function<void(const EvalResult&)> on_eval;
  const std::atomic<bool>* stop = nullptr;  // set (e.g. from a signal handler) to checkpoint and return
};

enum class TrainOutcome { finished, interrupted };

class GSS_API Trainer {
 public:
  // Opens the dataset and initialises from the SfM points, or continues from out_dir's checkpoint when
  // `resume` is set and one exists. Throws gss::InputError for bad input, naming the file.
  Trainer(Context& ctx, TrainConfig config, bool resume = false);
  ~Trainer();

  const TrainConfig& config() const { return config_; }
  const Dataset& dataset() const { return *dataset_; }
  int step_count() const { return step_; }
  float scene_scale() const { return scene_scale_; }
  uint32_t gaussian_count() const { return scene_.size(); }
  bool resumed() const { return resumed_; }
  // Benchmarks: switch the per-stage timer (TrainConfig::stage_timer) on or off between steps.
  void set_stage_timer(StageTimer* timer) { config_.stage_timer = timer; }

  // The whole run: steps up to config().iterations with the periodic outputs (ply/step_<N>.ply and the
  // checkpoint every save_every steps, train.csv every step), then the final point_cloud.ply, checkpoint,
  // evaluation and metrics.json. When *callbacks.stop becomes true it writes a checkpoint after the
  // current step and returns interrupted.
  TrainOutcome train(const TrainCallbacks& callbacks = {});
  // One training step: render a training view, loss, backward, Adam, densification.
  StepStats step();
  // PSNR/SSIM over the test views (renders clamped to [0, 1], as gsplat evaluates).
  EvalResult evaluate();
  // The model as host arrays, for PLY output.
  GaussianSet gaussians();
  // Atomic writes: the PLY through a temp file; the checkpoint as a folder switched in whole.
  void save_ply(const std::string& path);
  void save_checkpoint();
  void write_metrics(const EvalResult& result, double wall_seconds) const;

 private:
  void init_from_sfm();
  StepStats step_device();
  EvalResult evaluate_views(const std::function<std::vector<float>(const Camera&, const RenderSettings&)>& render_view);
  // gsscale: a view rendered from its visible rows; the model with the appearance read from the host.
  std::vector<float> render_offloaded(const Camera& cam, const RenderSettings& settings);
  GaussianSet gaussians_offloaded();
  StepStats step_gsscale();   // step_gsscale.cpp: the GS-Scale scheduler
  StepStats step_baseline();  // step_baseline.cpp: naive offloading, everything on the host
  void model_to_host();
  void model_to_device();
  bool densify_may_change(int step) const;
  RenderSettings train_settings(int step) const;  // background and SH degree of a training step
  // The loss of a rendered training view against its image (uploaded here); throws when not finite.
  LossResult training_loss(const Frame& frame, size_t view_index, const Image& target, int t);
  void check_loss(const LossResult& loss, size_t view_index, int t) const;  // throws when not finite
  // Fills the step's statistics (PSNR of the trained view from its render [H, W, 3], counts, time) and
  // advances the step count.
  void finish_step(StepStats& stats, const LossResult& loss, std::vector<float> render, const Image& target,
                   uint32_t visible, std::chrono::steady_clock::time_point start);
  // gsscale: the regions a view is rendered in (one empty region: whole), from its visible count.
  std::vector<PixelRect> split_regions(size_t view_index, uint32_t visible, const Camera& cam);
  std::vector<CheckpointSplit> checkpoint_splits() const;
  std::unique_ptr<HostAppearance> new_host_appearance(size_t rows) const;  // zero rows, this run's settings
  void appearance_to_host(const GaussianSet& init);  // from host arrays, zero moments
  // gsscale checkpoints: the appearance tensors by checkpoint name, to and from the host arrays.
  std::vector<float> host_tensor(const std::string& name) const;
  void appearance_from_checkpoint(const std::map<std::string, std::vector<float>>& tensors);
  // Runs f with the whole model on the device (baseline mode brings it over and back; gsscale never needs it).
  template <typename F>
  auto with_full_model(F&& f) {
    if (!host_model_) return f();
    model_to_device();
    struct Back {
      Trainer* t;
      ~Back() { t->model_to_host(); }
    } back{this};
    return f();
  }
  bool load_checkpoint();
  size_t pick_view(int step) const;
  std::array<float, 3> background_for(int step) const;
  float means_lr_at(int step) const;
  void write_comparison(const Dataset::View& view, const Image& truth, const std::vector<float>& render) const;
  void open_train_log();
  void log_step(const StepStats& s, double wall_seconds);

  Context& ctx_;
  TrainConfig config_;
  std::unique_ptr<Dataset> dataset_;
  std::vector<size_t> train_views_;
  TrainableScene scene_;
  std::unique_ptr<HostAppearance> host_;  // gsscale mode: the appearance half of the model
  std::unique_ptr<HostModel> host_model_;  // baseline mode: the whole model
  // gsscale: per training view, the regions it is rendered in once split (by count or by the budget).
  struct SplitPlan {
    std::vector<PixelRect> regions;
    bool forced = false;  // split because the device budget refused the view: kept whatever the count
  };
  std::map<size_t, SplitPlan> split_plans_;
  float scene_scale_ = 1.f;
  int step_ = 0;
  bool resumed_ = false;
  double wall_before_ = 0;  // training seconds of the run before a resume
  std::unique_ptr<std::ofstream> train_log_;
};

// Peak signal-to-noise ratio of two [H, W, C] images in [0, 1].
GSS_API double psnr(const std::vector<float>& a, const std::vector<float>& b);

}  // namespace gss
