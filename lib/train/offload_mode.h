// The offload modes behind the step outline (Trainer::Impl::step, trainer.cpp). A mode owns where the model
// lives and fills in the outline's parts for it, one file each:
//   mode_device.cpp    none      parameters, Adam moments and statistics all on the device
//   mode_baseline.cpp  baseline  the whole model in host memory; every parameter of the visible rows goes
//                                up each step, a dense host Adam updates every row (the paper's comparison)
//   mode_gsscale.cpp   gsscale   geometry on the device, appearance and its Adam in host memory (GS-Scale)
#pragma once
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "gsscale/dataset.h"
#include "gsscale/evaluate.h"
#include "gsscale/train_config.h"
#include "gsscale/train_stats.h"
#include "render/renderer.h"
#include "train/checkpoint_files.h"
#include "train/host_threads.h"
#include "train/loss.h"
#include "train/model.h"
#include "train/param_groups.h"

namespace gss {

class CullIndex;
class StageTimer;
struct HostAdamTraffic;

// What every mode works on besides its own state; owned by Trainer::Impl.
struct TrainState {
  Context& ctx;
  TrainConfig& config;  // benchmarks change the host Adam's schedule between steps (set_host_schedule)
  const Dataset& dataset;
  TrainableScene scene;  // the device's part of the model (baseline: only while a whole-model operation runs)
  float scene_scale = 1.f;
  StageTimer* timer = nullptr;  // benchmarks: per-stage wall times; null = off
  int serial_threads = 0;       // set_host_schedule's override of HostThreadSplit::serial (0: none)

  // A parameter group's learning rate at 0-based step `step` (train/param_groups.h).
  GroupLr lr(const ParamGroup& g, int step) const { return g.lr(config, scene_scale, step); }
};

// One training step as the outline hands it to each part.
struct StepView {
  int step = 0;  // 0-based index of the step being taken
  int t = 1;     // step + 1: Adam's step count and the densification schedule's
  size_t view_index = 0;
  Camera camera;  // at the step's size (coarse to fine)
  std::shared_ptr<const Image> target;
  RenderSettings settings;  // background and SH degree of the step
  bool full_size = true;    // not reduced by coarse to fine
};

// What render, loss and backward give the outline.
struct StepLoss {
  LossResult loss;
  std::vector<float> render;  // [H, W, 3] of the trained view, for its PSNR
  uint32_t parts = 1;         // the regions the view was rendered in (gsscale splits)
};

class OffloadMode {
 public:
  virtual ~OffloadMode() = default;

  // Where a new or loaded model's appearance goes first: gsscale's never visits the device.
  virtual bool appearance_on_host() const { return false; }
  // state.scene holds a model just initialised from `init` or loaded from a checkpoint (`host_tensors`: the
  // appearance tensors it held, where appearance_on_host); the mode moves the model to where it lives.
  virtual void place_model(const GaussianSet* init, const std::map<std::string, std::vector<float>>* host_tensors) = 0;

  // The step outline's parts, in the order it calls them.
  virtual uint32_t gather(const StepView& v) = 0;  // the rows the step renders, made ready on the device
  virtual StepLoss render_backward(const StepView& v) = 0;
  virtual void accumulate_stats(const StepView& v) = 0;  // densification statistics of the rows rendered
  virtual void optimize(const StepView& v) = 0;          // Adam on every parameter group
  virtual DensifyReport densify(const StepView& v) = 0;  // on the steps the schedule refines or resets
  // Called on every way out of a step, after a throw too: joins what the step left running and drops its
  // buffers.
  virtual void end_step() noexcept = 0;
  // Said after an out-of-device-memory error of the step (empty: the error is already explicit).
  virtual std::string out_of_memory_hint() const { return {}; }

  // The whole model.
  virtual EvalResult evaluate(const EvalOptions& options) = 0;
  virtual GaussianSet gaussians() = 0;
  virtual void save_checkpoint(const std::string& dir, const CheckpointInfo& info) = 0;

  // gsscale's split plans travel with the checkpoint (the other modes have none); restore_splits gets the
  // checkpoint's, already checked against the dataset.
  virtual std::vector<CheckpointSplit> checkpoint_splits() const { return {}; }
  virtual void restore_splits(const std::vector<CheckpointSplit>& /*splits*/) {}
  // gsscale's culling and host Adam counters, for tests and benchmarks (null / ignored elsewhere).
  virtual const CullIndex* cull_index() const { return nullptr; }
  virtual void set_host_adam_traffic(HostAdamTraffic* /*traffic*/) {}
};

std::unique_ptr<OffloadMode> make_device_mode(TrainState& state);
std::unique_ptr<OffloadMode> make_baseline_mode(TrainState& state);
std::unique_ptr<OffloadMode> make_gsscale_mode(TrainState& state);

// gsscale: the host Adam's OpenMP teams and priority (train/host_threads.h) for the run's settings.
HostThreadSplit host_thread_split(const TrainState& state);

// The modes' loss of a rendered view against the step's target (uploaded here); throws when not finite.
LossResult training_loss(TrainState& state, const Frame& frame, const StepView& v);
void check_loss(const TrainState& state, const LossResult& loss, const StepView& v);

}  // namespace gss
