// The baseline offload mode (the paper's comparison; docs/offload.md): the whole model lives in host memory.
// Each step the host culls, every parameter of the visible rows goes to the device for the forward and
// backward, and a dense host Adam updates every Gaussian. Densification, evaluation and checkpoints run on a
// device copy of the whole model (with_full_model).
#include <algorithm>
#include <cmath>
#include <optional>
#include <type_traits>

#include "gsscale/errors.h"
#include "runtime/timeline.h"
#include "train/checkpoint.h"
#include "train/densify.h"
#include "train/evaluate.h"
#include "train/host_model.h"
#include "train/offload_mode.h"

namespace gss {
namespace {

std::vector<float> gather_rows(const HostModel::Group& g, const std::vector<uint32_t>& ids) {
  std::vector<float> out(ids.size() * g.width);
#pragma omp parallel for schedule(static)
  for (long long j = 0; j < (long long)ids.size(); ++j)
    std::copy_n(g.param.data() + size_t(ids[j]) * g.width, g.width, out.data() + size_t(j) * g.width);
  return out;
}

void dense_adam(HostModel::Group& g, const std::vector<uint32_t>& ids, const Buffer& grad, int step, float lr) {
  const std::vector<float> host = grad.download<float>(ids.size() * g.width);
  g.adam.step(g.param.data(), g.m.data(), g.v.data(), ids.data(), host.data(), ids.size(), step, lr);
}

class BaselineMode final : public OffloadMode {
 public:
  explicit BaselineMode(TrainState& state) : s_(state) {}

 private:  // first, for its deduced return type
  // Runs f with a device copy of the host model, dropped on every way out, so the host model stays the
  // model whatever f does or throws; an f that changes the model (densification) passes adopt = true, and
  // only once f has returned does the device's model replace the host one.
  template <typename F>
  auto with_full_model(F&& f, bool adopt = false) {
    struct DropDeviceCopy {
      BaselineMode* mode;
      ~DropDeviceCopy() { mode->drop_device_model(); }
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

 public:
  // The device's model (initialised or loaded) becomes the host model.
  void place_model(const GaussianSet*, const std::map<std::string, std::vector<float>>*) override { model_to_host(); }

  uint32_t gather(const StepView& v) override {
    HostModel& hm = host_model();
    {  // Host culling (OpenMP): a conservative superset of the Gaussians the view sees.
      HostSpan span(Lane::host, "host cull");
      ids_ = host_cull(hm, v.camera, v.settings.projection.near_plane, v.settings.projection.far_plane);
    }
    subset_ = SceneBuffers{};
    subset_.n = uint32_t(ids_.size());
    subset_.sh_degree = s_.config.sh_degree;
    for (const ParamGroup& g : kParamGroups)
      subset_.*g.param = make_buffer(s_.ctx, "visible model", gather_rows(hm.*g.host, ids_));
    return subset_.n;
  }

  StepLoss render_backward(const StepView& v) override {
    frame_ = render_forward(s_.ctx, subset_, v.camera, v.settings);
    StepLoss out;
    out.loss = training_loss(s_, *frame_, v);
    grads_ = gss::render_backward(s_.ctx, subset_, *frame_, out.loss.v_render);
    out.render = download_render(*frame_);
    return out;
  }

  void accumulate_stats(const StepView& v) override {
    // On the host, with the device kernel's float operations.
    HostModel& hm = host_model();
    const size_t m = ids_.size();
    const std::vector<float> v2d = grads_->raster.v_means2d.download<float>(2 * m);
    const std::vector<int> radii = frame_->projection.radii.download<int>(2 * m);
    const float hw = 0.5f * float(v.camera.width), hh = 0.5f * float(v.camera.height);
    const float max_side = float(std::max(v.camera.width, v.camera.height));
    for (size_t j = 0; j < m; ++j) {
      if (radii[2 * j] <= 0 || radii[2 * j + 1] <= 0) continue;
      const float gx = v2d[2 * j] * hw, gy = v2d[2 * j + 1] * hh;
      hm.grad2d_sum[ids_[j]] += std::sqrt(gx * gx + gy * gy);
      hm.grad2d_count[ids_[j]] += 1u;
      const float screen = float(std::max(radii[2 * j], radii[2 * j + 1])) / max_side;
      hm.screen_size_max[ids_[j]] = std::max(hm.screen_size_max[ids_[j]], screen);
    }
  }

  void optimize(const StepView& v) override {
    // The gradients come back; dense host Adam over every Gaussian (zero gradient where unseen). A rate's
    // tail (SH's higher bands) is the host model's column scale (model_to_host).
    HostModel& hm = host_model();
    HostSpan span(Lane::host_optimizer, "dense host Adam");
    for (const ParamGroup& g : kParamGroups) dense_adam(hm.*g.host, ids_, g.scene_grad(*grads_), v.t, s_.lr(g, v.step).lr);
  }

  // The densified model replaces the host one only when densify_step returns; on a throw the host model
  // stays as it is (and so does the mode).
  DensifyReport densify(const StepView& v) override {
    return with_full_model(
        [&] { return densify_step(s_.ctx, s_.scene, v.t, s_.scene_scale, s_.config.densify, s_.config.seed); }, true);
  }

  void end_step() noexcept override {
    grads_.reset();
    frame_.reset();
    subset_ = SceneBuffers{};
  }

  EvalResult evaluate(const EvalOptions& options) override {
    return with_full_model([&] {
      return evaluate_test_views(s_.ctx, s_.dataset, [this](const Camera& cam, const RenderSettings& settings) {
        return download_render(render_forward(s_.ctx, s_.scene.params, cam, settings));
      }, options);
    });
  }

  GaussianSet gaussians() override {
    return with_full_model([this] { return download_gaussians(s_.scene); });
  }

  void save_checkpoint(const std::string& dir, const CheckpointInfo& info) override {
    with_full_model([&] { gss::save_checkpoint(dir, s_.scene, info); });
  }

 private:
  // Throws when an earlier failure lost the host model: only a failure between dropping the old host model
  // and adopting the densified one leaves none.
  HostModel& host_model() {
    if (!host_model_) throw Error("baseline offload: the host model was lost when an earlier step failed");
    return *host_model_;
  }

  void model_to_host() {
    const size_t n = s_.scene.size();
    const int K = s_.scene.params.K();
    // The old host model goes first, so host memory never holds two (the ledger's mapped-host peak).
    host_model_.reset();
    const GroupLr sh = s_.lr(kParamGroups[kShGroup], 0);
    auto fresh = std::make_unique<HostModel>(s_.ctx, n, K, double(sh.tail_lr) / double(sh.lr));
    HostModel& hm = *fresh;
    for (const ParamGroup& g : kParamGroups) {
      HostModel::Group& group = hm.*g.host;
      const AdamState& adam = s_.scene.*g.adam;
      (s_.scene.params.*g.param).read(group.param.data(), n * group.width * sizeof(float));
      adam.exp_avg.read(group.m.data(), n * group.width * sizeof(float));
      adam.exp_avg_sq.read(group.v.data(), n * group.width * sizeof(float));
    }
    s_.scene.grad2d_sum.read(hm.grad2d_sum.data(), n * sizeof(float));
    s_.scene.grad2d_count.read(hm.grad2d_count.data(), n * sizeof(uint32_t));
    s_.scene.screen_size_max.read(hm.screen_size_max.data(), n * sizeof(float));
    host_model_ = std::move(fresh);
    drop_device_model();
  }

  void model_to_device() {
    HostModel& hm = host_model();
    const size_t n = hm.rows;
    auto up = [&](const float* data, size_t count, const char* owner) {
      Buffer b(s_.ctx, owner, count * sizeof(float));
      b.write(data, count * sizeof(float));
      return b;
    };
    for (const ParamGroup& g : kParamGroups) {
      HostModel::Group& group = hm.*g.host;
      s_.scene.params.*g.param = up(group.param.data(), n * group.width, "gaussians");
      s_.scene.*g.adam = AdamState{up(group.m.data(), n * group.width, "adam"), up(group.v.data(), n * group.width, "adam")};
    }
    s_.scene.grad2d_sum = up(hm.grad2d_sum.data(), n, "densify stats");
    s_.scene.grad2d_count = Buffer(s_.ctx, "densify stats", n * sizeof(uint32_t));
    s_.scene.grad2d_count.write(hm.grad2d_count.data(), n * sizeof(uint32_t));
    s_.scene.screen_size_max = up(hm.screen_size_max.data(), n, "densify stats");
  }

  void drop_device_model() noexcept {
    for (const ParamGroup& g : kParamGroups) {
      s_.scene.params.*g.param = Buffer();
      s_.scene.*g.adam = AdamState{};
    }
    for (Buffer* b : {&s_.scene.grad2d_sum, &s_.scene.grad2d_count, &s_.scene.screen_size_max}) *b = Buffer();
    // A densification that threw part-way may have left its row count behind: the host model's holds.
    if (host_model_) s_.scene.params.n = uint32_t(host_model_->rows);
  }

  TrainState& s_;
  std::unique_ptr<HostModel> host_model_;  // the whole model
  // The step's visible rows, their device copy, forward pass and gradients.
  std::vector<uint32_t> ids_;
  SceneBuffers subset_;
  std::optional<Frame> frame_;
  std::optional<SceneGrads> grads_;
};

}  // namespace

std::unique_ptr<OffloadMode> make_baseline_mode(TrainState& state) { return std::make_unique<BaselineMode>(state); }

}  // namespace gss
