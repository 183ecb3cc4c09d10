// One training step in gsscale offload mode (GS-Scale; docs/offload.md), top to bottom. Geometry (means,
// log-scales, quaternions) and its Adam moments stay on the device, so culling runs there; appearance
// (opacity logits, SH) and its moments live in mapped host memory. Per step only the visible rows travel:
// their appearance, forwarded through the pending host Adam, goes up; their gradients come back and are
// applied by the host Adam while the device works on the next step.
#include <algorithm>
#include <chrono>
#include <exception>
#include <thread>

#include <omp.h>

#include "optim/adam.h"
#include "render/gather.h"
#include "render/renderer.h"
#include "render/stage_timer.h"
#include "runtime/timeline.h"
#include "train/host_threads.h"
#include "train/image_split.h"
#include "train/loss.h"
#include "train/trainer.h"

namespace gss {

StepStats Trainer::Impl::step_gsscale() {
  const auto t0 = std::chrono::steady_clock::now();
  StepStats stats;
  const int step = step_, t = step + 1;
  const size_t view_index = pick_view(step);
  const TrainingView view = training_view(view_index, step);
  const Camera& cam = view.camera;
  const RenderSettings settings = train_settings(step);
  const uint32_t n = scene_.size();
  const uint32_t K3 = 3 * uint32_t(scene_.params.K());
  StageTimer* timer = stage_timer_;
  stage_start(timer);

  // 1. Cull on the device from the resident geometry; only the visible ids come to the host.
  const VisibleSet visible = cull_index_.cull(ctx_, scene_.params.geometry(), cam, settings.projection);
  const uint32_t m = visible.count;
  stage_stop(timer, ctx_, "cull");

  // 2. The visible appearance, as the pending host Adam will leave it (parameter forwarding), is staged on
  // the host. A view rendered whole has its rows sent in ~32 MB chunks on the transfer queue as soon as
  // each chunk is staged, so the copy overlaps the staging of the next; the render waits on the events.
  const std::vector<PixelRect> regions = split_regions(view_index, m, cam);
  bool whole = regions.size() == 1 && regions[0].empty();
  std::vector<float> opacity(m), sh(size_t(m) * K3);
  struct TransfersDone {  // the staged rows outlive their uploads on every way out of this step
    Context& ctx;
    ~TransfersDone() { clFinish(ctx.transfer_queue()); }
  } transfers_done{ctx_};
  Buffer uploaded_opacity, uploaded_sh;
  {
    HostSpan span(Lane::host, "forward rows");
    if (whole) {
      try {
        uploaded_opacity = Buffer(ctx_, "visible appearance", size_t(m) * sizeof(float));
        uploaded_sh = Buffer(ctx_, "visible appearance", size_t(m) * K3 * sizeof(float));
      } catch (const OutOfDeviceMemory&) {  // the budget refuses even the rows: render in parts below
        uploaded_opacity = Buffer();
        uploaded_sh = Buffer();
        whole = false;
      }
    }
    std::vector<cl_event> uploads;
    const size_t chunk = std::max<size_t>(1, (size_t(32) << 20) / ((1 + size_t(K3)) * sizeof(float)));
    for (size_t a = 0; a < m; a += chunk) {
      const size_t b = std::min<size_t>(m, a + chunk);
      const std::vector<uint32_t> ids(visible.host.begin() + std::ptrdiff_t(a), visible.host.begin() + std::ptrdiff_t(b));
      host_->forward_rows(ids, opacity.data() + a, sh.data() + a * K3);
      if (!whole) continue;
      uploads.push_back(uploaded_opacity.write_async(opacity.data() + a, (b - a) * sizeof(float), a * sizeof(float)));
      uploads.push_back(uploaded_sh.write_async(sh.data() + a * K3, (b - a) * K3 * sizeof(float), a * K3 * sizeof(float)));
    }
    wait_on_compute(ctx_, uploads);
  }
  stage_stop(timer, ctx_, "forward");

  // 3. The host Adam of the previous step runs now, overlapping the device work below.
  // Joined on every path out of this scope: an exception from the device work below (e.g. an out-of-
  // memory refusal) must not leave a running thread behind (std::terminate).
  struct JoinedThread {
    std::thread thread;
    ~JoinedThread() {
      if (thread.joinable()) thread.join();
    }
  } host_adam;
  std::exception_ptr host_error;
  const int traffic_calls = host_->traffic ? host_->traffic->calls : 0;
  // Its OpenMP team leaves a CPU device's threads their cores ("Thread schedule" in docs/offload.md); at
  // SCHED_IDLE (host_idle_priority) it runs where the device leaves a core idle, and at normal priority
  // again once the step waits for it.
  const HostThreadSplit split = host_thread_split();
  std::atomic<long> host_tid{-1};
  if (config_.forwarding)
    host_adam.thread = std::thread([this, &host_error, &host_tid, split] {
      try {
        omp_set_num_threads(split.overlap);
        if (split.idle_priority) host_tid = lower_to_idle_priority();
        HostSpan span(Lane::host_optimizer, "host Adam (previous step)");
        host_->apply_pending();
      } catch (...) {
        host_error = std::current_exception();  // rethrown on this thread after the join
      }
    });

  // 4. Render, loss and backward of the visible subset (the same bits as rendering the whole model), in
  // balanced parts when the view sees too much (or the device budget refuses the whole view).
  const Image& target = *view.target;
  ViewInputs inputs{&scene_.params,
                    &visible,
                    &opacity,
                    &sh,
                    scene_.params.sh_degree,
                    whole ? &uploaded_opacity : nullptr,
                    whole ? &uploaded_sh : nullptr};
  inputs.cull = &cull_index_;
  ViewGrads grads = [&] {
    try {
      return view_gradients(ctx_, inputs, cam, settings, target, config_.ssim_lambda, regions, timer);
    } catch (const OutOfDeviceMemory& e) {
      throw OutOfDeviceMemory(
          "view " + dataset_->view(view_index).name +
          " does not fit the device budget, even rendered in parts (raise TrainConfig::device_budget): " + e.what());
    }
  }();
  if (grads.regions != regions && training_reduction(step) == 1) split_plans_[view_index] = SplitPlan{grads.regions, true};
  check_loss(grads.loss, view_index, t);
  stats.parts = uint32_t(grads.regions.size());

  // 5. Geometry: device Adam over every Gaussian (zero gradient where unseen, as in the resident mode) reading
  // the compact subset gradients through the slot map, so no full-size gradient is ever allocated; then the
  // densification statistics of the visible rows.
  for (const ParamGroup& g : kParamGroups) {
    if (!g.geometry) continue;
    AdamState& moments = scene_.*g.adam;
    adam_step_slots(ctx_, scene_.params.*g.param, moments.exp_avg, moments.exp_avg_sq, grads.*g.view_grad,
                    visible.slots, n, g.width, adam_params(lr_at(g, step), g.width), t);
  }
  stage_stop(timer, ctx_, "adam");
  cull_index_.geometry_moved(ctx_, scene_.params.geometry());  // refit the cull index's cells
  stage_stop(timer, ctx_, "cull_refit");
  accumulate_grad_stats_subset(ctx_, scene_, grads.v_means2d, grads.radii, visible.ids, m, cam.width, cam.height);
  stage_stop(timer, ctx_, "stats");

  // 6. The appearance gradients (on the host already) are applied by the next step: on its thread under
  // the device work, or (without forwarding) in the step after the device work.
  if (host_adam.thread.joinable()) {
    const auto wait_start = std::chrono::steady_clock::now();
    restore_priority(host_tid);  // what is left runs at normal priority while the step waits
    host_adam.thread.join();
    // What of the host Adam ran before this wait, i.e. under steps 4-5 (benchmarks' overlap_fraction).
    if (host_->traffic && !host_error && host_->traffic->calls > traffic_calls) host_->traffic->add_hidden(wait_start);
  }
  if (host_error) std::rethrow_exception(host_error);
  {
    // A host Adam run here (without forwarding, after ctx_.finish()) has the cores to itself: the in-step team.
    struct TeamSize {
      int before = omp_get_max_threads();
      explicit TeamSize(int n) { omp_set_num_threads(n); }
      ~TeamSize() { omp_set_num_threads(before); }
    } team(split.serial);
    if (!config_.forwarding) {
      // Without forwarding the previous step's host Adam runs here, after this step's device work, not
      // under it: the same work as forwarding (the rows were staged through it, replaying their skipped
      // moves), so the same bits, without the overlap.
      ctx_.finish();
      HostSpan span(Lane::host_optimizer, "host Adam (previous step)");
      host_->apply_pending();
    }
    host_->apply_pending();  // no-op after the thread or the serial run above
    host_->pending.step = t;
    host_->pending.ids = visible.host;
    host_->pending.v_opacity = std::move(grads.v_opacity);
    host_->pending.v_sh = std::move(grads.v_sh);
  }
  stage_stop(timer, ctx_, "host");

  // 7. Densification and opacity resets: decided on the device from the geometry, the statistics and the
  // opacity logits (4 bytes a Gaussian, uploaded for it); the host rebuilds its appearance rows from the
  // plan, so the SH and the appearance moments never visit the device.
  if (densify_may_change(t)) {
    host_->sync();
    scene_.params.opacity_logits = Buffer(ctx_, "densify opacity", size_t(n) * sizeof(float));
    scene_.params.opacity_logits.write(host_->opacity.data(), size_t(n) * sizeof(float));
    HostAppearanceHooks hooks;
    hooks.refine = [this](const std::vector<uint32_t>& codes, const std::vector<uint32_t>& offsets, uint32_t rows) {
      host_ = refined_appearance(ctx_, *host_, codes, offsets, rows);
    };
    hooks.reset_opacity = [this](float max_logit) { reset_opacity(*host_, max_logit); };
    stats.densify = densify_step(ctx_, scene_, t, scene_scale_, config_.densify, config_.seed, &hooks);
    cull_index_.model_changed();
    scene_.params.opacity_logits = Buffer();
  }
  ctx_.finish();
  stage_stop(timer, ctx_, "densify");

  finish_step(stats, grads.loss, std::move(grads.render), target, m, t0);
  stage_stop(timer, ctx_, "other");
  return stats;
}

std::vector<float> Trainer::Impl::render_offloaded(const Camera& cam, const RenderSettings& settings) {
  const VisibleSet visible = cull_index_.cull(ctx_, scene_.params.geometry(), cam, settings.projection);
  std::vector<float> opacity(visible.count), sh(size_t(visible.count) * 3 * scene_.params.K());
  host_->forward_rows(visible.host, opacity.data(), sh.data());
  ViewInputs inputs{&scene_.params, &visible, &opacity, &sh, scene_.params.sh_degree};
  inputs.cull = &cull_index_;
  return render_view(ctx_, inputs, cam, settings);
}

GaussianSet Trainer::Impl::gaussians_offloaded() {
  host_->sync();
  const size_t n = scene_.size();
  GaussianSet g;
  g.sh_degree = scene_.params.sh_degree;
  g.means = scene_.params.means.download<float>(3 * n);
  g.quats = scene_.params.quats.download<float>(4 * n);
  g.log_scales = scene_.params.log_scales.download<float>(3 * n);
  g.opacity_logits = host_->opacity.to_floats();
  g.sh_coeffs = host_->sh.to_floats();
  return g;
}

std::unique_ptr<HostAppearance> Trainer::Impl::new_host_appearance(size_t rows) const {
  // The appearance's rates do not change with the step (param_groups.h).
  const GroupLr opacity = lr_at(kParamGroups[kOpacityGroup], 0), sh = lr_at(kParamGroups[kShGroup], 0);
  auto h = std::make_unique<HostAppearance>(ctx_, rows, scene_.params.K(), config_.deferred,
                                            AppearanceLrs{opacity.lr, sh.lr, sh.tail_lr}, config_.host_precision);
  h->traffic = host_adam_traffic_;
  return h;
}

void Trainer::Impl::appearance_to_host(const GaussianSet& init) {
  host_ = new_host_appearance(init.size());
  std::copy(init.opacity_logits.begin(), init.opacity_logits.end(), host_->opacity.data());
  std::copy(init.sh_coeffs.begin(), init.sh_coeffs.end(), host_->sh.data());
}

namespace {

// The host arrays behind the checkpoint's appearance tensors, by tensor name.
std::vector<std::pair<std::string, HostArray*>> checkpoint_arrays(HostAppearance& h) {
  return {{"opacity_logits", &h.opacity}, {"opacity_exp_avg", &h.opacity_m}, {"opacity_exp_avg_sq", &h.opacity_v},
          {"sh_coeffs", &h.sh},           {"sh_exp_avg", &h.sh_m},           {"sh_exp_avg_sq", &h.sh_v}};
}

}  // namespace

std::vector<float> Trainer::Impl::host_tensor(const std::string& name) const {
  for (const auto& [tensor, array] : checkpoint_arrays(*host_))
    if (tensor == name) return array->to_floats();
  throw Error("checkpoint: no host tensor named " + name);
}

void Trainer::Impl::appearance_from_checkpoint(const std::map<std::string, std::vector<float>>& tensors) {
  host_ = new_host_appearance(scene_.size());
  for (const auto& [name, array] : checkpoint_arrays(*host_)) {
    const auto it = tensors.find(name);
    if (it == tensors.end() || it->second.size() != array->size())
      throw InputError("checkpoint: the appearance tensor " + name + " is missing or of the wrong size");
    array->from_floats(it->second.data());
  }
}

}  // namespace gss
