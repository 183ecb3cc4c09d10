// The gsscale offload mode (GS-Scale; docs/offload.md). Geometry (means, log-scales, quaternions) and its
// Adam moments stay on the device, so culling runs there; appearance (opacity logits, SH) and its moments
// live in mapped host memory. Per step only the visible rows travel: their appearance, forwarded through
// the pending host Adam, goes up; their gradients come back and are applied by the host Adam while the
// device works on the next step.
#include <omp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <exception>
#include <optional>
#include <thread>

#include "gsscale/errors.h"
#include "optim/adam.h"
#include "render/bin.h"
#include "render/cull_index.h"
#include "render/gather.h"
#include "render/stage_timer.h"
#include "runtime/context.h"
#include "runtime/timeline.h"
#include "train/checkpoint.h"
#include "train/densify.h"
#include "train/evaluate.h"
#include "train/host_appearance.h"
#include "train/host_threads.h"
#include "train/image_split.h"
#include "train/offload_mode.h"

namespace gss {

HostThreadSplit host_thread_split(const TrainState& state) {
  HostThreadSplit s = host_thread_split(state.ctx.device(), state.config.host_threads, state.config.host_idle_priority);
  if (state.serial_threads > 0) s.serial = state.serial_threads;
  return s;
}

namespace {

// The host arrays behind the checkpoint's appearance tensors, by tensor name.
std::vector<std::pair<std::string, HostArray*>> checkpoint_arrays(HostAppearance& h) {
  return {{"opacity_logits", &h.opacity}, {"opacity_exp_avg", &h.opacity_m}, {"opacity_exp_avg_sq", &h.opacity_v},
          {"sh_coeffs", &h.sh},           {"sh_exp_avg", &h.sh_m},           {"sh_exp_avg_sq", &h.sh_v}};
}

class GsscaleMode final : public OffloadMode {
 public:
  // The context's buffer pool is off while this mode trains: its buffers follow the visible count, so the
  // pool held a quarter of the peak more for no measured gain (docs/benchmarks.md, seventh round), and
  // device memory is what this mode saves.
  explicit GsscaleMode(TrainState& state) : s_(state), pool_was_on_(state.ctx.impl().buffers->enabled()) {
    s_.ctx.impl().buffers->set_enabled(false);
  }
  ~GsscaleMode() override {
    end_step();
    s_.ctx.impl().buffers->set_enabled(pool_was_on_);
  }

  bool appearance_on_host() const override { return true; }

  void place_model(const GaussianSet* init, const std::map<std::string, std::vector<float>>* host_tensors) override {
    if (init) {
      host_ = new_host_appearance(init->size());
      std::copy(init->opacity_logits.begin(), init->opacity_logits.end(), host_->opacity.data());
      std::copy(init->sh_coeffs.begin(), init->sh_coeffs.end(), host_->sh.data());
      return;
    }
    host_ = new_host_appearance(s_.scene.size());
    for (const auto& [name, array] : checkpoint_arrays(*host_)) {
      const auto it = host_tensors->find(name);
      if (it == host_tensors->end() || it->second.size() != array->size())
        throw InputError("checkpoint: the appearance tensor " + name + " is missing or of the wrong size");
      array->from_floats(it->second.data());
    }
  }

  // 1. Cull on the device from the resident geometry; only the visible ids come to the host. 2. The visible
  // appearance, as the pending host Adam will leave it (parameter forwarding), is staged on the host and
  // sent to the device (or, on a device that shares host memory, read where it is). 3. The host Adam
  // of the previous step starts, overlapping the device work of the parts that follow.
  uint32_t gather(const StepView& v) override {
    visible_ = cull_index_.cull(s_.ctx, s_.scene.params.geometry(), v.camera, v.settings.projection);
    const uint32_t m = visible_.count;
    const uint32_t K3 = 3 * uint32_t(s_.scene.params.K());
    stage_stop(s_.timer, s_.ctx, "cull");

    regions_ = split_regions(v, m);
    whole_ = regions_.size() == 1 && regions_[0].empty();
    // forward_rows writes every row; the vectors keep their capacity from step to step.
    opacity_.resize(m);
    sh_.resize(size_t(m) * K3);
    {
      HostSpan span(Lane::host, "forward rows");
      if (s_.ctx.impl().zero_copy)
        stage_in_shared_memory(m, K3);
      else
        stage_and_upload(m, K3);
    }
    stage_stop(s_.timer, s_.ctx, "forward");

    // Its OpenMP team leaves a CPU device's threads their cores ("Thread schedule" in docs/offload.md); at
    // SCHED_IDLE (host_idle_priority) it runs where the device leaves a core idle, and at normal priority
    // again once the step waits for it (optimize). Without forwarding it runs in optimize instead.
    split_ = host_thread_split(s_);
    traffic_calls_ = host_->traffic ? host_->traffic->calls : 0;
    host_error_ = nullptr;
    host_tid_ = -1;
    if (s_.config.forwarding)
      host_adam_ = std::thread([this] {
        try {
          omp_set_num_threads(split_.overlap);
          if (split_.idle_priority) host_tid_ = lower_to_idle_priority();
          HostSpan span(Lane::host_optimizer, "host Adam (previous step)");
          host_->apply_pending();
        } catch (...) {
          host_error_ = std::current_exception();  // rethrown on the step's thread after the join
        }
      });
    return m;
  }

  // Render, loss and backward of the visible subset (the same bits as rendering the whole model), in
  // balanced parts when the view sees too much (or the device budget refuses the whole view).
  StepLoss render_backward(const StepView& v) override {
    ViewInputs inputs{&s_.scene.params, &visible_, &opacity_, &sh_, s_.scene.params.sh_degree,
                      whole_ ? &uploaded_opacity_ : nullptr, whole_ ? &uploaded_sh_ : nullptr};
    inputs.cull = &cull_index_;
    inputs.v_sh_storage = &spare_v_sh_;
    try {
      grads_ = view_gradients(s_.ctx, inputs, v.camera, v.settings, *v.target, s_.config.ssim_lambda, regions_,
                              s_.timer);
    } catch (const OutOfDeviceMemory& e) {
      throw OutOfDeviceMemory("view " + s_.dataset.view(v.view_index).name +
                              " does not fit the device budget, even rendered in parts (raise "
                              "TrainConfig::device_budget): " + e.what());
    }
    if (grads_->regions != regions_ && v.full_size) split_plans_[v.view_index] = SplitPlan{grads_->regions, true};
    check_loss(s_, grads_->loss, v);
    StepLoss out;
    out.loss = std::move(grads_->loss);
    out.render = std::move(grads_->render);
    out.parts = uint32_t(grads_->regions.size());
    return out;
  }

  void accumulate_stats(const StepView& v) override {
    accumulate_grad_stats_subset(s_.ctx, s_.scene, grads_->v_means2d, grads_->radii, visible_.ids, visible_.count,
                                 v.camera.width, v.camera.height);
    stage_stop(s_.timer, s_.ctx, "stats");
  }

  // Geometry: device Adam over every Gaussian (zero gradient where unseen, as in the resident mode) reading
  // the compact subset gradients through the slot map, so no full-size gradient is ever allocated. The
  // means and log-scales move in one pass that also marks the cull index's cells they leave (so the index
  // refits those cells without reading the geometry again). The appearance gradients (on the host already)
  // are applied by the next step: on its thread under the device work, or (without forwarding) in the step
  // after the device work.
  void optimize(const StepView& v) override {
    const uint32_t n = s_.scene.size();
    auto tensor = [&](size_t group) {
      const ParamGroup& g = kParamGroups[group];
      return SlotTensor{s_.scene.params.*g.param, s_.scene.*g.adam, (*grads_).*g.view_grad,
                        adam_params(s_.lr(g, v.step), g.width)};
    };
    const std::optional<CellCheck> check = cull_index_.moved_rows_check(s_.scene.params.geometry());
    adam_geometry_slots(s_.ctx, tensor(kMeansGroup), tensor(kLogScalesGroup), visible_.slots, n, v.t,
                        check ? &*check : nullptr);
    for (size_t group = 0; group < kParamGroups.size(); ++group) {  // the other geometry: the quaternions
      if (!kParamGroups[group].geometry || group == kMeansGroup || group == kLogScalesGroup) continue;
      const SlotTensor t = tensor(group);
      adam_step_slots(s_.ctx, t.param, t.moments.exp_avg, t.moments.exp_avg_sq, t.grad, visible_.slots, n,
                      kParamGroups[group].width, t.params, v.t);
    }
    stage_stop(s_.timer, s_.ctx, "adam");
    cull_index_.geometry_moved(s_.ctx, s_.scene.params.geometry(), check.has_value());  // refit the marked cells
    stage_stop(s_.timer, s_.ctx, "cull_refit");

    if (host_adam_.joinable()) {
      const auto wait_start = std::chrono::steady_clock::now();
      restore_priority(host_tid_);  // what is left runs at normal priority while the step waits
      host_adam_.join();
      // What of the host Adam ran before this wait, i.e. under the device work (benchmarks' overlap_fraction).
      if (host_->traffic && !host_error_ && host_->traffic->calls > traffic_calls_) host_->traffic->add_hidden(wait_start);
    }
    if (host_error_) std::rethrow_exception(host_error_);
    {
      // A host Adam run here (without forwarding, after ctx.finish()) has the cores to itself: the in-step team.
      struct TeamSize {
        int before = omp_get_max_threads();
        explicit TeamSize(int n) { omp_set_num_threads(n); }
        ~TeamSize() { omp_set_num_threads(before); }
      } team(split_.serial);
      if (!s_.config.forwarding) {
        // Without forwarding the previous step's host Adam runs here, after this step's device work, not
        // under it: the same work as forwarding (the rows were staged through it, replaying their skipped
        // moves), so the same bits, without the overlap.
        s_.ctx.finish();
        HostSpan span(Lane::host_optimizer, "host Adam (previous step)");
        host_->apply_pending();
      }
      host_->apply_pending();  // no-op after the thread or the serial run above
      host_->pending.step = v.t;
      host_->pending.ids = visible_.host;
      host_->pending.v_opacity = std::move(grads_->v_opacity);
      host_->pending.v_sh.swap(grads_->v_sh);  // the applied step's vector becomes the next download's
    }
    stage_stop(s_.timer, s_.ctx, "host");
  }

  // Decided on the device from the geometry, the statistics and the opacity logits (4 bytes a Gaussian,
  // uploaded for it); the host rebuilds its appearance rows from the plan, so the SH and the appearance
  // moments never visit the device.
  DensifyReport densify(const StepView& v) override {
    const uint32_t n = s_.scene.size();
    host_->sync();
    s_.scene.params.opacity_logits = Buffer(s_.ctx, "densify opacity", size_t(n) * sizeof(float));
    s_.scene.params.opacity_logits.write(host_->opacity.data(), size_t(n) * sizeof(float));
    HostAppearanceHooks hooks;
    hooks.refine = [this](const std::vector<uint32_t>& codes, const std::vector<uint32_t>& offsets, uint32_t rows) {
      host_ = refined_appearance(s_.ctx, *host_, codes, offsets, rows);
    };
    hooks.reset_opacity = [this](float max_logit) { reset_opacity(*host_, max_logit); };
    const DensifyReport report = densify_step(s_.ctx, s_.scene, v.t, s_.scene_scale, s_.config.densify, s_.config.seed, &hooks);
    cull_index_.model_changed();
    s_.scene.params.opacity_logits = Buffer();
    return report;
  }

  // The host Adam thread is joined first (an exception from the device work, e.g. an out-of-memory refusal,
  // must not leave it running: std::terminate), then the uploads finish, so the next step may restage the
  // rows in the same vectors.
  void end_step() noexcept override {
    if (host_adam_.joinable()) host_adam_.join();
    clFinish(s_.ctx.transfer_queue());
    if (grads_) spare_v_sh_ = std::move(grads_->v_sh);
    grads_.reset();
    uploaded_opacity_ = Buffer();
    uploaded_sh_ = Buffer();
    cull_index_.recycle(std::move(visible_));  // every reader of its slot map is enqueued; the next cull reuses it
  }

  // Each test view is rendered from its visible rows, as in training: the device never holds the whole model.
  EvalResult evaluate(const EvalOptions& options) override {
    host_->sync();
    return evaluate_test_views(s_.ctx, s_.dataset, [this](const Camera& cam, const RenderSettings& settings) {
      const VisibleSet visible = cull_index_.cull(s_.ctx, s_.scene.params.geometry(), cam, settings.projection);
      std::vector<float> opacity(visible.count), sh(size_t(visible.count) * 3 * s_.scene.params.K());
      host_->forward_rows(visible.host, opacity.data(), sh.data());
      ViewInputs inputs{&s_.scene.params, &visible, &opacity, &sh, s_.scene.params.sh_degree};
      inputs.cull = &cull_index_;
      return render_view(s_.ctx, inputs, cam, settings);
    }, options);
  }

  GaussianSet gaussians() override {
    host_->sync();
    const size_t n = s_.scene.size();
    const SceneBuffers& p = s_.scene.params;
    GaussianSet g;
    g.sh_degree = p.sh_degree;
    g.means = p.means.download<float>(3 * n);
    g.quats = p.quats.download<float>(4 * n);
    g.log_scales = p.log_scales.download<float>(3 * n);
    g.opacity_logits = host_->opacity.to_floats();
    g.sh_coeffs = host_->sh.to_floats();
    return g;
  }

  // The appearance tensors are written from host memory.
  void save_checkpoint(const std::string& dir, const CheckpointInfo& info) override {
    host_->sync();
    gss::save_checkpoint(dir, s_.scene, info, [this](const std::string& name) {
      for (const auto& [tensor, array] : checkpoint_arrays(*host_))
        if (tensor == name) return array->to_floats();
      throw Error("checkpoint: no host tensor named " + name);
    });
  }

  std::vector<CheckpointSplit> checkpoint_splits() const override {
    std::vector<CheckpointSplit> out;
    for (const auto& [view, plan] : split_plans_) {
      CheckpointSplit s{uint32_t(view), plan.forced, {}};
      for (const PixelRect& r : plan.regions) s.regions.push_back({r.x0, r.y0, r.x1, r.y1});
      out.push_back(std::move(s));
    }
    return out;
  }

  // The split plan travels with the checkpoint, so a resumed run sums its gradients in the same parts.
  void restore_splits(const std::vector<CheckpointSplit>& splits) override {
    for (const CheckpointSplit& split : splits) {
      SplitPlan plan{{}, split.forced};
      for (const auto& r : split.regions) plan.regions.push_back(PixelRect{r[0], r[1], r[2], r[3]});
      split_plans_[split.view] = std::move(plan);
    }
  }

  const CullIndex* cull_index() const override { return &cull_index_; }

  // The host appearance exists from place_model on, so the counter is handed to it here too (and to every
  // one densification builds, through new_host_appearance and refined_appearance).
  void set_host_adam_traffic(HostAdamTraffic* traffic) override {
    traffic_ = traffic;
    host_->traffic = traffic;
  }

 private:
  // The device reads host memory (a CPU device): the whole view's render reads the staged rows where they
  // are, through buffers wrapping them, and nothing is copied.
  void stage_in_shared_memory(uint32_t m, uint32_t K3) {
    host_->forward_rows(visible_.host, opacity_.data(), sh_.data());
    if (!whole_) return;
    try {
      uploaded_opacity_ = Buffer::wrap_host(s_.ctx, "visible appearance", opacity_.data(), size_t(m) * sizeof(float));
      uploaded_sh_ = Buffer::wrap_host(s_.ctx, "visible appearance", sh_.data(), size_t(m) * K3 * sizeof(float));
    } catch (const OutOfDeviceMemory&) {
      render_in_parts();
    }
  }

  // The budget refuses even the whole view's rows: the view is rendered in parts, from the host rows.
  void render_in_parts() {
    uploaded_opacity_ = Buffer();
    uploaded_sh_ = Buffer();
    whole_ = false;
  }

  // A view rendered whole has its staged rows sent in ~32 MB chunks on the transfer queue as soon as each
  // chunk is staged, so the copy overlaps the staging of the next; the render waits on the events.
  void stage_and_upload(uint32_t m, uint32_t K3) {
    if (whole_) {
      try {
        uploaded_opacity_ = Buffer(s_.ctx, "visible appearance", size_t(m) * sizeof(float));
        uploaded_sh_ = Buffer(s_.ctx, "visible appearance", size_t(m) * K3 * sizeof(float));
      } catch (const OutOfDeviceMemory&) {
        render_in_parts();
      }
    }
    std::vector<cl_event> uploads;
    const size_t chunk = std::max<size_t>(1, (size_t(32) << 20) / ((1 + size_t(K3)) * sizeof(float)));
    for (size_t a = 0; a < m; a += chunk) {
      const size_t b = std::min<size_t>(m, a + chunk);
      const std::vector<uint32_t> ids(visible_.host.begin() + std::ptrdiff_t(a),
                                      visible_.host.begin() + std::ptrdiff_t(b));
      host_->forward_rows(ids, opacity_.data() + a, sh_.data() + a * K3);
      if (!whole_) continue;
      uploads.push_back(uploaded_opacity_.write_async(opacity_.data() + a, (b - a) * sizeof(float), a * sizeof(float)));
      uploads.push_back(
          uploaded_sh_.write_async(sh_.data() + a * K3, (b - a) * K3 * sizeof(float), a * K3 * sizeof(float)));
    }
    wait_on_compute(s_.ctx, uploads);
  }

  std::unique_ptr<HostAppearance> new_host_appearance(size_t rows) const {
    // The appearance's rates do not change with the step (param_groups.h).
    const GroupLr opacity = s_.lr(kParamGroups[kOpacityGroup], 0), sh = s_.lr(kParamGroups[kShGroup], 0);
    auto h = std::make_unique<HostAppearance>(s_.ctx, rows, s_.scene.params.K(), s_.config.deferred,
                                              AppearanceLrs{opacity.lr, sh.lr, sh.tail_lr}, s_.config.host_precision);
    h->traffic = traffic_;
    return h;
  }

  // The regions a view is rendered in (one empty region: whole), from its visible count. Plans of reduced
  // views (coarse to fine) are made afresh each step, not kept.
  std::vector<PixelRect> split_regions(const StepView& v, uint32_t visible) {
    const bool over = s_.config.split_threshold > 0 && double(visible) > double(s_.config.split_threshold) * s_.scene.size();
    const auto it = split_plans_.find(v.view_index);
    if (v.full_size && it != split_plans_.end() && (over || it->second.forced)) return it->second.regions;
    if (!over) return {PixelRect{}};
    // Balanced once, with the Gaussians of the first step that needs it (the paper balances before training).
    PixelRect a, b;
    if (!split_balanced(s_.ctx, s_.scene.params.geometry(), v.camera, v.settings.projection, whole_view(v.camera), a, b))
      return {PixelRect{}};
    if (v.full_size) split_plans_[v.view_index] = SplitPlan{{a, b}, false};
    return {a, b};
  }

  TrainState& s_;
  bool pool_was_on_;
  std::unique_ptr<HostAppearance> host_;  // the appearance half of the model
  CullIndex cull_index_;                  // culling from a spatial index (GSS_CULL_INDEX=0: brute force)
  HostAdamTraffic* traffic_ = nullptr;    // benchmarks; not owned
  // Per training view, the regions it is rendered in once split (by count or by the budget).
  struct SplitPlan {
    std::vector<PixelRect> regions;
    bool forced = false;  // split because the device budget refused the view: kept whatever the count
  };
  std::map<size_t, SplitPlan> split_plans_;

  // The step: its visible rows, their staged appearance (and its device copy when rendered whole), the
  // previous step's host Adam running under the device work, and the view's gradients.
  VisibleSet visible_;
  std::vector<PixelRect> regions_;
  bool whole_ = true;
  std::vector<float> opacity_, sh_;  // [M], [M, 3K], kept (with their capacity) from step to step
  Buffer uploaded_opacity_, uploaded_sh_;
  std::thread host_adam_;
  std::exception_ptr host_error_;
  std::atomic<long> host_tid_{-1};
  HostThreadSplit split_;
  int traffic_calls_ = 0;
  std::optional<ViewGrads> grads_;
  std::vector<float> spare_v_sh_;  // storage for the next step's SH gradients (ViewInputs::v_sh_storage)
};

}  // namespace

std::unique_ptr<OffloadMode> make_gsscale_mode(TrainState& state) { return std::make_unique<GsscaleMode>(state); }

}  // namespace gss
