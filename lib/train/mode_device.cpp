// The device-resident mode (offload none): parameters, Adam moments and gradient statistics all live on the
// OpenCL device; the host only picks views, uploads target images and reads loss values.
#include <optional>

#include "optim/adam.h"
#include "render/stage_timer.h"
#include "train/checkpoint.h"
#include "train/densify.h"
#include "train/evaluate.h"
#include "train/offload_mode.h"

namespace gss {
namespace {

class DeviceMode final : public OffloadMode {
 public:
  explicit DeviceMode(TrainState& state) : s_(state) {}

  void place_model(const GaussianSet*, const std::map<std::string, std::vector<float>>*) override {}

  uint32_t gather(const StepView&) override { return s_.scene.size(); }  // every Gaussian is there

  StepLoss render_backward(const StepView& v) override {
    frame_ = render_forward(s_.ctx, s_.scene.params, v.camera, v.settings);
    stage_stop(s_.timer, s_.ctx, "render");
    StepLoss out;
    out.loss = training_loss(s_, *frame_, v);
    stage_stop(s_.timer, s_.ctx, "loss");
    grads_ = gss::render_backward(s_.ctx, s_.scene.params, *frame_, out.loss.v_render);
    stage_stop(s_.timer, s_.ctx, "backward");
    out.render = download_render(*frame_);
    return out;
  }

  void accumulate_stats(const StepView& v) override {
    accumulate_grad_stats(s_.ctx, s_.scene, grads_->raster.v_means2d, frame_->projection.radii, v.camera.width,
                          v.camera.height);
    stage_stop(s_.timer, s_.ctx, "stats");
  }

  void optimize(const StepView& v) override {
    // Dense: every Gaussian every step, as torch.optim.Adam in gsplat.
    const uint32_t n = s_.scene.size();
    for (const ParamGroup& g : kParamGroups) {
      AdamState& moments = s_.scene.*g.adam;
      const uint32_t width = g.row_width(s_.scene.params.K());
      adam_step(s_.ctx, s_.scene.params.*g.param, moments.exp_avg, moments.exp_avg_sq, g.scene_grad(*grads_),
                size_t(n) * width, adam_params(s_.lr(g, v.step), width), v.t);
    }
    stage_stop(s_.timer, s_.ctx, "adam");
  }

  DensifyReport densify(const StepView& v) override {
    return densify_step(s_.ctx, s_.scene, v.t, s_.scene_scale, s_.config.densify, s_.config.seed);
  }

  void end_step() noexcept override {
    grads_.reset();
    frame_.reset();
  }

  std::string out_of_memory_hint() const override {
    return "TrainConfig::offload = none keeps the whole model, its Adam state and the step's buffers on the "
           "device; try TrainConfig::offload = gsscale";
  }

  EvalResult evaluate(const EvalOptions& options) override {
    return evaluate_test_views(s_.ctx, s_.dataset, [this](const Camera& cam, const RenderSettings& settings) {
      return download_render(render_forward(s_.ctx, s_.scene.params, cam, settings));
    }, options);
  }

  GaussianSet gaussians() override { return download_gaussians(s_.scene); }

  void save_checkpoint(const std::string& dir, const CheckpointInfo& info) override {
    gss::save_checkpoint(dir, s_.scene, info);
  }

 private:
  TrainState& s_;
  std::optional<Frame> frame_;       // the step's forward pass, kept for its backward
  std::optional<SceneGrads> grads_;  // the step's gradients of every Gaussian
};

}  // namespace

std::unique_ptr<OffloadMode> make_device_mode(TrainState& state) { return std::make_unique<DeviceMode>(state); }

}  // namespace gss
