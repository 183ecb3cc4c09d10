// One training step in baseline offload mode (the paper's comparison; docs/offload.md), top to bottom: the
// whole model lives in host memory; the host culls, gathers every parameter of the visible rows for the
// device, and after the device's forward and backward runs a dense Adam over every Gaussian.
#include <algorithm>
#include <chrono>
#include <cmath>

#include "gsscale/errors.h"
#include "render/renderer.h"
#include "runtime/timeline.h"
#include "train/host_model.h"
#include "train/loss.h"
#include "train/trainer.h"

namespace gss {
namespace {

std::vector<float> gather(const HostModel::Group& g, const std::vector<uint32_t>& ids) {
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

}  // namespace

StepStats Trainer::Impl::step_baseline() {
  const auto t0 = std::chrono::steady_clock::now();
  StepStats stats;
  const int step = step_, t = step + 1;
  const size_t view_index = pick_view(step);
  const TrainingView view = training_view(view_index, step);
  const Camera& cam = view.camera;
  const RenderSettings settings = train_settings(step);
  HostModel& hm = host_model();

  // 1. Host culling (OpenMP): a conservative superset of the Gaussians the view sees.
  const std::vector<uint32_t> ids = [&] {
    HostSpan span(Lane::host, "host cull");
    return host_cull(hm, cam, settings.projection.near_plane, settings.projection.far_plane);
  }();
  const uint32_t m = uint32_t(ids.size());

  // 2. Every parameter of those rows goes to the device.
  SceneBuffers subset;
  subset.n = m;
  subset.sh_degree = config_.sh_degree;
  for (const ParamGroup& g : kParamGroups)
    subset.*g.param = make_buffer(ctx_, "visible model", gather(hm.*g.host, ids));

  // 3. Forward, loss and backward on the device.
  const Frame frame = render_forward(ctx_, subset, cam, settings);
  const Image& target = *view.target;
  const LossResult loss = training_loss(frame, view_index, target, t);
  const SceneGrads grads = render_backward(ctx_, subset, frame, loss.v_render);

  // 4. The gradients come back; dense host Adam over every Gaussian (zero gradient where unseen).
  {
    HostSpan span(Lane::host_optimizer, "dense host Adam");
    // A rate's tail (SH's higher bands) is the host model's column scale (model_to_host).
    for (const ParamGroup& g : kParamGroups) dense_adam(hm.*g.host, ids, g.scene_grad(grads), t, lr_at(g, step).lr);
  }

  // 5. Densification statistics on the host (the device kernel's float operations).
  {
    const std::vector<float> v2d = grads.raster.v_means2d.download<float>(2 * size_t(m));
    const std::vector<int> radii = frame.projection.radii.download<int>(2 * size_t(m));
    const float hw = 0.5f * float(cam.width), hh = 0.5f * float(cam.height);
    const float max_side = float(std::max(cam.width, cam.height));
    for (size_t j = 0; j < m; ++j) {
      if (radii[2 * j] <= 0 || radii[2 * j + 1] <= 0) continue;
      const float gx = v2d[2 * j] * hw, gy = v2d[2 * j + 1] * hh;
      hm.grad2d_sum[ids[j]] += std::sqrt(gx * gx + gy * gy);
      hm.grad2d_count[ids[j]] += 1u;
      const float screen = float(std::max(radii[2 * j], radii[2 * j + 1])) / max_side;
      hm.screen_size_max[ids[j]] = std::max(hm.screen_size_max[ids[j]], screen);
    }
  }

  // 6. Densification needs the whole model on the device: a copy goes up, and the densified model
  // replaces the host one only when densify_step returns (on a throw the host model stays as it is).
  if (densify_may_change(t))
    stats.densify = with_full_model(
        [&] { return densify_step(ctx_, scene_, t, scene_scale_, config_.densify, config_.seed); }, true);
  ctx_.finish();
  finish_step(stats, loss, download_render(frame), target, m, t0);
  return stats;
}

void Trainer::Impl::model_to_host() {
  const size_t n = scene_.size();
  const int K = scene_.params.K();
  // The old host model goes first, so host memory never holds two (the ledger's mapped-host peak).
  host_model_.reset();
  const GroupLr sh = lr_at(kParamGroups[kShGroup], 0);
  auto fresh = std::make_unique<HostModel>(ctx_, n, K, double(sh.tail_lr) / double(sh.lr));
  HostModel& hm = *fresh;
  auto down = [&](HostModel::Group& g, Buffer& p, AdamState& a) {
    p.read(g.param.data(), n * g.width * sizeof(float));
    a.exp_avg.read(g.m.data(), n * g.width * sizeof(float));
    a.exp_avg_sq.read(g.v.data(), n * g.width * sizeof(float));
  };
  for (const ParamGroup& g : kParamGroups) down(hm.*g.host, scene_.params.*g.param, scene_.*g.adam);
  scene_.grad2d_sum.read(hm.grad2d_sum.data(), n * sizeof(float));
  scene_.grad2d_count.read(hm.grad2d_count.data(), n * sizeof(uint32_t));
  scene_.screen_size_max.read(hm.screen_size_max.data(), n * sizeof(float));
  host_model_ = std::move(fresh);
  drop_device_model();
}

void Trainer::Impl::drop_device_model() noexcept {
  for (const ParamGroup& g : kParamGroups) {
    scene_.params.*g.param = Buffer();
    scene_.*g.adam = AdamState{};
  }
  for (Buffer* b : {&scene_.grad2d_sum, &scene_.grad2d_count, &scene_.screen_size_max}) *b = Buffer();
  // A densification that threw part-way may have left its row count behind: the host model's holds.
  if (host_model_) scene_.params.n = uint32_t(host_model_->rows);
}

HostModel& Trainer::Impl::host_model() {
  // Only a failure between dropping the old host model and adopting the densified one leaves none.
  if (!host_model_) throw Error("baseline offload: the host model was lost when an earlier step failed");
  return *host_model_;
}

void Trainer::Impl::model_to_device() {
  HostModel& hm = host_model();
  const size_t n = hm.rows;
  auto up = [&](const float* data, size_t count, const char* owner) {
    Buffer b(ctx_, owner, count * sizeof(float));
    b.write(data, count * sizeof(float));
    return b;
  };
  auto group = [&](HostModel::Group& g, Buffer& p, AdamState& a) {
    p = up(g.param.data(), n * g.width, "gaussians");
    a = AdamState{up(g.m.data(), n * g.width, "adam"), up(g.v.data(), n * g.width, "adam")};
  };
  for (const ParamGroup& g : kParamGroups) group(hm.*g.host, scene_.params.*g.param, scene_.*g.adam);
  scene_.grad2d_sum = up(hm.grad2d_sum.data(), n, "densify stats");
  scene_.grad2d_count = Buffer(ctx_, "densify stats", n * sizeof(uint32_t));
  scene_.grad2d_count.write(hm.grad2d_count.data(), n * sizeof(uint32_t));
  scene_.screen_size_max = up(hm.screen_size_max.data(), n, "densify stats");
}

}  // namespace gss
