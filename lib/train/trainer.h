// gss::Trainer::Impl: trains a capture to a 3DGS model with the gsplat/Inria recipe. One step is the
// outline in trainer.cpp (Impl::step); where the model lives and what each part does there is the offload
// mode's (train/offload_mode.h: mode_device.cpp, mode_baseline.cpp, mode_gsscale.cpp).
#pragma once
#include <array>
#include <chrono>
#include <cstdint>
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "gsscale/dataset.h"
#include "gsscale/trainer.h"
#include "train/host_appearance.h"
#include "train/host_threads.h"
#include "train/offload_mode.h"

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
  float scene_scale() const { return state_->scene_scale; }
  uint32_t gaussian_count() const { return state_->scene.size(); }
  bool resumed() const { return resumed_; }
  // Benchmarks only (gsscale-bench offload): per-stage wall times of step() (each stage waits for the
  // device, which serializes the pipeline; switch it on or off between steps) and the host Adam's time and
  // bytes. Not owned; null = off.
  void set_stage_timer(StageTimer* timer) { state_->timer = timer; }
  const CullIndex& cull_index() const;  // gsscale's culling (tests); throws in the other modes
  // gsscale: the host Adam's OpenMP teams and priority this run uses (train/host_threads.h), from
  // config().host_threads / host_idle_priority and the device.
  HostThreadSplit host_thread_split() const { return gss::host_thread_split(*state_); }
  // Benchmarks only (gsscale-bench offload's "gsscale-schedules" row): another schedule from the next step
  // on; serial_threads 0 = every core. Switching between steps keeps the bits (a pending host Adam is
  // applied by whichever schedule comes next).
  void set_host_schedule(bool forwarding, int host_threads, bool idle_priority, int serial_threads) {
    config_.forwarding = forwarding;
    config_.host_threads = host_threads;
    config_.host_idle_priority = idle_priority;
    state_->serial_threads = serial_threads;
  }
  // gsscale: the host Adam's time and bytes (benchmarks); ignored by the other modes.
  void set_host_adam_traffic(HostAdamTraffic* traffic) { mode_->set_host_adam_traffic(traffic); }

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
  bool load_checkpoint();
  // The step's view, camera, target and render settings (the outline's first line).
  StepView step_view(int step) const;
  size_t pick_view(int step) const;
  std::array<float, 3> background_for(int step) const;
  bool densify_may_change(int step) const;
  RenderSettings train_settings(int step) const;  // background and SH degree of a training step
  // Fills the step's statistics (PSNR of the trained view from its render [H, W, 3], counts, time) and
  // advances the step count.
  void finish_step(StepStats& stats, StepLoss out, const Image& target, uint32_t visible,
                   std::chrono::steady_clock::time_point start);
  void open_train_log();
  void log_step(const StepStats& s, double wall_seconds);

  Context& ctx_;
  TrainConfig config_;
  std::unique_ptr<Dataset> dataset_;
  std::vector<size_t> train_views_;
  std::unique_ptr<TrainState> state_;  // the scene and what the mode's parts share
  std::unique_ptr<OffloadMode> mode_;  // fixed at construction (config_.offload); destroyed before state_
  // Coarse to fine: reduced training images of a fixed background, (view, factor) -> image, dropped whole
  // when they pass a quarter of the image cache's cap.
  mutable std::map<std::pair<size_t, int>, std::shared_ptr<const Image>> reduced_images_;
  mutable size_t reduced_bytes_ = 0;
  int step_ = 0;
  bool resumed_ = false;
  double wall_before_ = 0;  // training seconds of the run before a resume
  std::unique_ptr<std::ofstream> train_log_;
};

}  // namespace gss
