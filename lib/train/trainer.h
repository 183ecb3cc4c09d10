// gss::Trainer::Impl: trains a COLMAP capture to a 3DGS model with the gsplat/Inria recipe.
// In the device-resident mode (--offload none) parameters, Adam moments and gradient statistics all live
// on the OpenCL device; the host only picks views, uploads target images and reads loss values. The
// offload modes are in step_gsscale.cpp and step_baseline.cpp.
#pragma once
#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <type_traits>
#include <vector>

#include "gsscale/dataset.h"
#include "gsscale/trainer.h"
#include "optim/deferred_adam.h"
#include "train/checkpoint_files.h"
#include "train/densify.h"
#include "train/host_appearance.h"
#include "train/host_model.h"
#include "train/host_threads.h"
#include "train/image_split.h"
#include "train/loss.h"
#include "train/model.h"
#include "train/param_groups.h"

namespace gss {

class StageTimer;

// The library's side of gss::Trainer (gsscale/trainer.h documents the public members, which forward here).
class Trainer::Impl {
 public:
  Impl(Context& ctx, TrainConfig config, bool resume);
  ~Impl();

  const TrainConfig& config() const { return config_; }
  const Dataset& dataset() const { return *dataset_; }
  int step_count() const { return step_; }
  float scene_scale() const { return scene_scale_; }
  uint32_t gaussian_count() const { return scene_.size(); }
  bool resumed() const { return resumed_; }
  // Benchmarks only (gsscale-bench offload): per-stage wall times of step() (each stage waits for the
  // device, which serializes the pipeline; switch it on or off between steps) and the host Adam's time and
  // bytes. Not owned; null = off.
  void set_stage_timer(StageTimer* timer) { stage_timer_ = timer; }
  const CullIndex& cull_index() const { return cull_index_; }  // gsscale's culling (tests)
  // gsscale: the host Adam's OpenMP teams and priority this run uses (train/host_threads.h), from
  // config().host_threads / host_idle_priority and the device.
  HostThreadSplit host_thread_split() const {
    HostThreadSplit s = gss::host_thread_split(ctx_.device(), config_.host_threads, config_.host_idle_priority);
    if (serial_threads_ > 0) s.serial = serial_threads_;
    return s;
  }
  // Benchmarks only (gsscale-bench offload's "gsscale-schedules" row): another schedule from the next step
  // on; serial_threads 0 = every core. Switching between steps keeps the bits (a pending host Adam is
  // applied by whichever schedule comes next).
  void set_host_schedule(bool forwarding, int host_threads, bool idle_priority, int serial_threads) {
    config_.forwarding = forwarding;
    config_.host_threads = host_threads;
    config_.host_idle_priority = idle_priority;
    serial_threads_ = serial_threads;
  }
  // The host appearance exists from the constructor on, so the counter is handed to it here too (and to
  // every one densification builds, through new_host_appearance / refined_appearance).
  void set_host_adam_traffic(HostAdamTraffic* traffic) {
    host_adam_traffic_ = traffic;
    if (mode_ == Offload::gsscale) host_->traffic = traffic;
  }

  // What gss::Trainer's members of the same names do (gsscale/trainer.h).
  TrainOutcome train(const TrainCallbacks& callbacks = {});
  StepStats step();
  EvalResult evaluate();
  GaussianSet gaussians();
  void save_ply(const std::string& path);
  void save_checkpoint();
  void write_metrics(const EvalResult& result, double wall_seconds) const;

  // What step `step` trains a view on: its camera and captured image at the step's size (coarse to fine,
  // training_reduction), the image composited over the step's background when the dataset keeps the
  // alpha (random backgrounds). Reduced images of a fixed background are kept for the next visit.
  struct TrainingView {
    Camera camera;
    std::shared_ptr<const Image> target;
  };
  TrainingView training_view(size_t view_index, int step) const;
  int training_reduction(int step) const;  // 1 = full size

 private:
  void init_model();  // from the capture's points, or random ones (TrainConfig::random_init)
  StepStats step_device();
  // gsscale: a view rendered from its visible rows; the model with the appearance read from the host.
  std::vector<float> render_offloaded(const Camera& cam, const RenderSettings& settings);
  GaussianSet gaussians_offloaded();
  StepStats step_gsscale();   // step_gsscale.cpp: the GS-Scale scheduler
  StepStats step_baseline();  // step_baseline.cpp: naive offloading, everything on the host
  // Baseline: the device's whole model becomes the host model (at the start, and after densification);
  // a device copy of the host model (with_full_model); the device copy released (never throws).
  void model_to_host();
  void model_to_device();
  void drop_device_model() noexcept;
  HostModel& host_model();  // throws when an earlier failure lost it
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
  // `cam` is the step's (training_view); plans of reduced views are made afresh each step, not kept.
  std::vector<PixelRect> split_regions(size_t view_index, uint32_t visible, const Camera& cam);
  std::vector<CheckpointSplit> checkpoint_splits() const;
  std::unique_ptr<HostAppearance> new_host_appearance(size_t rows) const;  // zero rows, this run's settings
  void appearance_to_host(const GaussianSet& init);  // from host arrays, zero moments
  // gsscale checkpoints: the appearance tensors by checkpoint name, to and from the host arrays.
  std::vector<float> host_tensor(const std::string& name) const;
  void appearance_from_checkpoint(const std::map<std::string, std::vector<float>>& tensors);
  // Runs f with the whole model on the device (gsscale never needs it). Baseline mode uploads a copy of
  // its host model for f and drops the copy on every way out, so the host model stays the model whatever
  // f does or throws; an f that changes the model (densification) passes adopt = true, and only once f
  // has returned does the device's model replace the host one.
  template <typename F>
  auto with_full_model(F&& f, bool adopt = false) {
    if (mode_ != Offload::baseline) return f();
    struct DropDeviceCopy {
      Impl* t;
      ~DropDeviceCopy() { t->drop_device_model(); }
    } drop{this};
    model_to_device();
    if constexpr (std::is_void_v<std::invoke_result_t<F&>>) {
      f();
      if (adopt) model_to_host();
    } else {
      auto result = f();
      if (adopt) model_to_host();
      return result;
    }
  }
  bool load_checkpoint();
  size_t pick_view(int step) const;
  std::array<float, 3> background_for(int step) const;
  // A parameter group's learning rate at 0-based step `step` (train/param_groups.h).
  GroupLr lr_at(const ParamGroup& group, int step) const { return group.lr(config_, scene_scale_, step); }
  void open_train_log();
  void log_step(const StepStats& s, double wall_seconds);

  using Offload = TrainConfig::Offload;

  Context& ctx_;
  TrainConfig config_;
  int serial_threads_ = 0;  // set_host_schedule's override of HostThreadSplit::serial (0: none)
  // Where the model lives, fixed at construction (config_.offload): none = the device holds it all;
  // baseline = host_model_ holds it all; gsscale = the device holds the geometry, host_ the appearance.
  const Offload mode_;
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
  // Coarse to fine: reduced training images of a fixed background, (view, factor) -> image, dropped whole
  // when they pass a quarter of the image cache's cap.
  mutable std::map<std::pair<size_t, int>, std::shared_ptr<const Image>> reduced_images_;
  mutable size_t reduced_bytes_ = 0;
  float scene_scale_ = 1.f;
  int step_ = 0;
  bool resumed_ = false;
  double wall_before_ = 0;  // training seconds of the run before a resume
  std::unique_ptr<std::ofstream> train_log_;
  StageTimer* stage_timer_ = nullptr;
  HostAdamTraffic* host_adam_traffic_ = nullptr;
  CullIndex cull_index_;  // gsscale: culling from a spatial index (GSS_CULL_INDEX=0: brute force)
};

}  // namespace gss
