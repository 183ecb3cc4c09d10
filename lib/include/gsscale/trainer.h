// gss::Trainer: trains a capture (COLMAP, Blender or nerfstudio) to a 3DGS model (gsplat/Inria recipe). gss::TrainConfig holds the
// run's settings (gsscale/train_config.h); step() / evaluate() / save_ply() / save_checkpoint() drive a
// run by hand, train(callbacks) runs it whole with progress (on_step) and evaluation (on_eval) callbacks
// and a stop flag.
#pragma once
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "gsscale/context.h"
#include "gsscale/dataset.h"
#include "gsscale/export.h"
#include "gsscale/gaussians.h"
#include "gsscale/train_config.h"
#include "gsscale/train_stats.h"

namespace gss {

// What train() reports to its caller while it runs, and how the caller asks it to stop.
struct TrainCallbacks {
  std::function<void(const StepStats&)> on_step;
  std::function<void(const EvalResult&)> on_eval;
  const std::atomic<bool>* stop = nullptr;  // set (e.g. from a signal handler) to checkpoint and return
};

enum class TrainOutcome { finished, interrupted };

class GSS_API Trainer {
 public:
  // Opens the dataset and initialises from its points (random ones when it has none, or with
  // config.random_init), or continues from out_dir's checkpoint when `resume` is set and one exists.
  // Throws gss::InputError for bad input, naming the file. `ctx` must outlive the Trainer.
  Trainer(Context& ctx, TrainConfig config, bool resume = false);
  ~Trainer();
  Trainer(const Trainer&) = delete;
  Trainer& operator=(const Trainer&) = delete;

  const TrainConfig& config() const;
  const Dataset& dataset() const;
  int step_count() const;        // steps completed
  float scene_scale() const;     // the camera centres' extent that scales the means' learning rate
  uint32_t gaussian_count() const;
  bool resumed() const;          // continued from a checkpoint

  // The whole run: steps up to config().iterations with the periodic outputs (ply/step_<N>.ply and the
  // checkpoint every save_every steps, train.csv every step), then the final point_cloud.ply, checkpoint,
  // evaluation and metrics.json. When *callbacks.stop becomes true it writes a checkpoint after the
  // current step and returns interrupted.
  TrainOutcome train(const TrainCallbacks& callbacks = {});
  // One training step: render a training view, loss, backward, Adam, densification.
  StepStats step();
  // PSNR/SSIM, and LPIPS unless config().eval_lpips is off or its weights are missing (gss::evaluate_model
  // says when it is NaN), over the test views (renders clamped to [0, 1], as gsplat evaluates).
  EvalResult evaluate();
  // The model as host arrays, for PLY output.
  GaussianSet gaussians();
  // Atomic writes: the PLY through a temp file; the checkpoint as a folder switched in whole.
  void save_ply(const std::string& path);
  void save_checkpoint();
  // OUT/metrics.json for an evaluation (wall_seconds: the training time to report).
  void write_metrics(const EvalResult& result, double wall_seconds) const;

  // The library's side (the training state and the step schedulers), defined in the library only.
  class Impl;
  Impl& impl() { return *impl_; }

 private:
  std::unique_ptr<Impl> impl_;
};

// The options a Trainer opens config.data_dir with (images folder, downscale, test split, cache cap,
// background, undistortion), e.g. to score another model on the same views (gss::evaluate_model).
GSS_API DatasetOptions dataset_options(const TrainConfig& config);

// Peak signal-to-noise ratio of two [H, W, C] images in [0, 1].
GSS_API double psnr(const std::vector<float>& a, const std::vector<float>& b);

}  // namespace gss
