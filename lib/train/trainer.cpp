#include "train/trainer.h"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <sstream>

#include "core/bytes.h"
#include "core/composite.h"
#include "core/image_decode.h"
#include "core/log.h"
#include "gsscale/dataset.h"
#include "gsscale/errors.h"
#include "gsscale/image.h"
#include "gsscale/ledger.h"
#include "gsscale/ply.h"
#include "render/bin.h"
#include "render/renderer.h"
#include "render/stage_timer.h"
#include "runtime/timeline.h"
#include "train/checkpoint.h"
#include "train/densify.h"
#include "train/evaluate.h"
#include "train/init.h"
#include "train/loss.h"
#include "train/spatial_order.h"

namespace gss {
namespace {

namespace fs = std::filesystem;
using Offload = TrainConfig::Offload;

// SplitMix64: a stateless hash, so the view order and random backgrounds depend on (seed, step) only
// and a resumed run continues exactly where the interrupted one was.
uint64_t mix(uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

std::string dataset_fingerprint(const Dataset& d) {
  uint64_t h = kFnv1aOffset;
  for (size_t i = 0; i < d.size(); ++i) {
    const Dataset::View& v = d.view(i);
    h = fnv1a(v.name, h);
    h = mix(h ^ uint64_t(v.camera.width) << 32 ^ uint64_t(v.camera.height));
  }
  char buf[64];
  std::snprintf(buf, sizeof buf, "%zu views, %016llx", d.size(), static_cast<unsigned long long>(h));
  return buf;
}

}  // namespace

DatasetOptions dataset_options(const TrainConfig& config) {
  DatasetOptions options;
  options.images_dir = config.images_dir;
  options.downscale = config.downscale;
  options.test_every = config.test_every;
  options.cache_bytes = config.image_cache_bytes;
  options.background = config.background;
  options.undistort = config.undistort;
  options.view_subset = config.view_subset;
  options.point_subset = config.point_subset;
  // A random background needs the alpha: each step composites the target over its own colour.
  if (config.random_background) options.alpha = "mask";
  return options;
}

double psnr(const std::vector<float>& a, const std::vector<float>& b) {
  double se = 0;
  for (size_t i = 0; i < a.size(); ++i) se += (double(a[i]) - b[i]) * (double(a[i]) - b[i]);
  const double mse = se / std::max<size_t>(a.size(), 1);
  return mse > 0 ? -10.0 * std::log10(mse) : INFINITY;
}

Trainer::Impl::Impl(Context& ctx, TrainConfig config, bool resume) : ctx_(ctx), config_(std::move(config)) {
  if (config_.iterations < 0) throw InputError("TrainConfig::iterations must be >= 0");
  if (config_.sh_degree < 0 || config_.sh_degree > 3) throw InputError("TrainConfig::sh_degree must be in 0..3");
  if (!(config_.scene_scale >= 0.f) || !std::isfinite(config_.scene_scale))
    throw InputError("TrainConfig::scene_scale must be finite and >= 0");
  dataset_ = std::make_unique<Dataset>(Dataset::open(config_.data_dir, dataset_options(config_)));
  train_views_ = dataset_->train_views();
  if (train_views_.empty())
    throw InputError(config_.data_dir + ": no training views (all held out by TrainConfig::test_every)");
  if (config_.device_budget > 0) ctx_.ledger().set_device_budget(config_.device_budget);
  state_ = std::make_unique<TrainState>(TrainState{ctx_, config_, *dataset_, {}});
  switch (config_.offload) {
    case Offload::none: mode_ = make_device_mode(*state_); break;
    case Offload::baseline: mode_ = make_baseline_mode(*state_); break;
    case Offload::gsscale: mode_ = make_gsscale_mode(*state_); break;
  }
  try {
    if (!(resume && load_checkpoint())) init_model();  // a resumed run never draws again
  } catch (const OutOfDeviceMemory& e) {
    // Before the first step: nothing would fit, so say what the resident model needs.
    throw OutOfDeviceMemory(
        std::string("the model does not fit the device budget before training starts (") +
        (config_.offload == Offload::none
             ? "TrainConfig::offload = none keeps everything on the device; try TrainConfig::offload = gsscale"
             : "the geometry and its Adam moments stay on the device: 120 bytes per Gaussian") +
        "): " + e.what());
  }
}

Trainer::Impl::~Impl() = default;

void Trainer::Impl::init_model() {
  const std::vector<Camera> cams = dataset_->cameras();
  state_->scene_scale = config_.scene_scale > 0.f ? config_.scene_scale : gss::scene_scale(cams);
  const PointCloud& points = dataset_->points();
  GaussianSet init;
  if (points.size() > 0 && !config_.random_init) {
    init = init_from_points(points.xyz, points.rgb, config_.sh_degree, config_.init_opacity);
  } else {
    if (config_.random_init_points == 0)
      throw InputError(config_.data_dir +
                       (points.size() > 0 ? ": random initialisation"
                                          : ": the capture has no initial points, and random initialisation") +
                       " has TrainConfig::random_init_points 0");
    const auto [lo, hi] = random_init_box(cams, config_.random_init_extent);
    const PointCloud cloud = random_point_cloud(config_.random_init_points, lo, hi, config_.seed);
    init = init_from_points(cloud.xyz, cloud.rgb, config_.sh_degree, config_.init_opacity);
  }
  if (config_.spatial_order) init = permuted(init, morton_order(init.means));
  // gsscale: the appearance goes straight to host memory, so the device never holds the whole model.
  state_->scene = make_trainable_scene(ctx_, init, !mode_->appearance_on_host());
  mode_->place_model(&init, nullptr);
  step_ = 0;
}

bool Trainer::Impl::load_checkpoint() {
  const fs::path dir = fs::path(config_.out_dir) / "checkpoint";
  if (!fs::exists(dir / "state.json")) return false;
  CheckpointInfo info;
  // gsscale: the appearance goes straight to host memory, as at initialisation.
  const bool appearance_on_host = mode_->appearance_on_host();
  std::map<std::string, std::vector<float>> host_tensors;
  state_->scene = gss::load_checkpoint(ctx_, dir.string(), dataset_fingerprint(*dataset_), info,
                                       appearance_on_host ? &host_tensors : nullptr);
  // A checkpoint the run cannot use is an InputError, whichever mode reads it: the SH degree before the
  // host arrays are sized by it.
  if (state_->scene.params.sh_degree != config_.sh_degree)
    throw InputError("checkpoint " + dir.string() + " has SH degree " + std::to_string(state_->scene.params.sh_degree) +
                     ", the run asks for " + std::to_string(config_.sh_degree));
  step_ = info.step;
  state_->scene_scale = info.scene_scale;
  for (const CheckpointSplit& split : info.splits) {
    // gsscale's split plans: each must name a view and tile its image.
    if (split.view >= dataset_->size())
      throw InputError("checkpoint " + dir.string() + ": a split plan names view " + std::to_string(split.view) +
                       " of " + std::to_string(dataset_->size()));
    for (const auto& r : split.regions) {
      const Camera& cam = dataset_->view(split.view).camera;
      if (r[2] > cam.width || r[3] > cam.height || r[0] % kTileSize || r[1] % kTileSize)
        throw InputError("checkpoint " + dir.string() + ": a split region of view " + std::to_string(split.view) +
                         " is not a tile-aligned part of its " + std::to_string(cam.width) + "x" +
                         std::to_string(cam.height) + " image");
    }
  }
  mode_->place_model(nullptr, &host_tensors);
  mode_->restore_splits(info.splits);
  resumed_ = true;
  return true;
}

size_t Trainer::Impl::pick_view(int step) const {
  // A fresh permutation of the training views every epoch, from (seed, epoch): Fisher-Yates on hashes.
  const size_t n = train_views_.size();
  const uint64_t epoch = uint64_t(step) / n;
  std::vector<size_t> order(n);
  std::iota(order.begin(), order.end(), 0);
  for (size_t i = n - 1; i > 0; --i) std::swap(order[i], order[mix(mix(config_.seed) ^ epoch * 1000003u ^ i) % (i + 1)]);
  return train_views_[order[uint64_t(step) % n]];
}

std::array<float, 3> Trainer::Impl::background_for(int step) const {
  if (!config_.random_background) return config_.background;
  std::array<float, 3> bg;
  for (int c = 0; c < 3; ++c) bg[c] = float(mix(mix(config_.seed + 7) ^ (uint64_t(step) * 3 + c)) >> 40) / float(1 << 24);
  return bg;
}

bool Trainer::Impl::densify_may_change(int t) const {
  // Never on the run's last step: its model is evaluated and saved right after, and a refine or opacity
  // reset would be measured before it could settle (gsplat's 0-based schedule never does it either when
  // the step count is a multiple of refine_every).
  return t < config_.iterations && densify_due(t, config_.densify);
}

int Trainer::Impl::training_reduction(int step) const {
  if (config_.num_downscales <= 0 || config_.resolution_schedule <= 0) return 1;
  return 1 << std::max(0, config_.num_downscales - step / config_.resolution_schedule);
}

Trainer::Impl::TrainingView Trainer::Impl::training_view(size_t view_index, int step) const {
  const Camera& full = dataset_->view(view_index).camera;
  std::shared_ptr<const Image> image = dataset_->image_shared(view_index);
  const bool fixed = image->channels == 3;  // else composited over this step's background
  if (!fixed) image = std::make_shared<const Image>(composite_over(*image, background_for(step)));
  const int factor = training_reduction(step);
  if (factor == 1) return {full, image};
  // The dataset's own downscale rule: round half up, intrinsics divided by the factor.
  Camera cam = full;
  cam.width = std::max(1, (full.width + factor / 2) / factor);
  cam.height = std::max(1, (full.height + factor / 2) / factor);
  const float s = 1.0f / float(factor);
  cam.fx *= s;
  cam.fy *= s;
  cam.cx *= s;
  cam.cy *= s;
  const auto key = std::make_pair(view_index, factor);
  if (fixed) {
    const auto it = reduced_images_.find(key);
    if (it != reduced_images_.end()) return {cam, it->second};
  }
  auto reduced = std::make_shared<const Image>(resize_area(*image, cam.width, cam.height));
  if (fixed) {
    const size_t bytes = reduced->pixels.size() * sizeof(float);
    if (reduced_bytes_ + bytes > config_.image_cache_bytes / 4) {
      reduced_images_.clear();
      reduced_bytes_ = 0;
    }
    reduced_images_[key] = reduced;
    reduced_bytes_ += bytes;
  }
  return {cam, reduced};
}

RenderSettings Trainer::Impl::train_settings(int step) const {
  RenderSettings settings;
  settings.background = background_for(step);
  settings.sh_degree = std::min(config_.sh_degree, step / std::max(config_.sh_degree_interval, 1));
  return settings;
}

void Trainer::Impl::finish_step(StepStats& stats, StepLoss out, const Image& target, uint32_t visible,
                                std::chrono::steady_clock::time_point start) {
  // PSNR of the view just trained on (from the image the loss saw; cheap next to the step).
  std::vector<float>& render = out.render;
  for (float& v : render) v = std::clamp(v, 0.f, 1.f);
  stats.psnr = psnr(render, target.pixels);
  step_ += 1;
  stats.step = step_;
  stats.loss = out.loss.loss;
  stats.l1 = out.loss.l1;
  stats.ssim = out.loss.ssim;
  stats.gaussians = gaussian_count();
  stats.visible = visible;
  stats.parts = out.parts;
  stats.sh_degree = train_settings(step_ - 1).sh_degree;
  stats.device_bytes = ctx_.ledger().current(Residency::device);
  stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

LossResult training_loss(TrainState& state, const Frame& frame, const StepView& v) {
  const Buffer target_buffer = make_buffer(state.ctx, "target image", v.target->pixels);
  LossResult loss = image_loss(state.ctx, frame.image.render, target_buffer, frame.camera.width, frame.camera.height,
                               state.config.ssim_lambda);
  check_loss(state, loss, v);
  return loss;
}

void check_loss(const TrainState& state, const LossResult& loss, const StepView& v) {
  if (!std::isfinite(loss.loss))
    throw Error("training diverged at step " + std::to_string(v.t) + ": the loss is " + std::to_string(loss.loss) +
                " on view " + state.dataset.view(v.view_index).name);
}

const CullIndex& Trainer::Impl::cull_index() const {
  const CullIndex* index = mode_->cull_index();
  if (!index) throw Error("the cull index belongs to TrainConfig::offload = gsscale");
  return *index;
}

StepView Trainer::Impl::step_view(int step) const {
  StepView v;
  v.step = step;
  v.t = step + 1;
  v.view_index = pick_view(step);
  TrainingView view = training_view(v.view_index, step);
  v.camera = view.camera;
  v.target = std::move(view.target);
  v.settings = train_settings(step);
  v.full_size = training_reduction(step) == 1;
  return v;
}

// One training step, the same outline in every offload mode; the mode fills in each part where its model
// lives (train/offload_mode.h).
StepStats Trainer::Impl::step() {
  if (Timeline* timeline = Timeline::active()) timeline->begin_step(step_ + 1);
  const auto start = std::chrono::steady_clock::now();
  StageTimer* timer = state_->timer;
  stage_start(timer);
  const StepView v = step_view(step_);
  StepStats stats;
  struct EndStep {  // on every way out: the mode joins and drops what the step left
    OffloadMode& mode;
    ~EndStep() { mode.end_step(); }
  } end_step{*mode_};
  try {
    // 1. The rows the view sees, made ready on the device (cull and gather; the resident mode has all).
    const uint32_t visible = mode_->gather(v);
    // 2. Render, loss and backward (in balanced parts where gsscale splits the view).
    StepLoss out = mode_->render_backward(v);
    // 3. The densification statistics of the rows rendered, then 4. Adam on every parameter group.
    mode_->accumulate_stats(v);
    mode_->optimize(v);
    // 5. Densification and pruning (gsplat's default strategy) on the schedule's steps.
    if (densify_may_change(v.t)) stats.densify = mode_->densify(v);
    ctx_.finish();
    stage_stop(timer, ctx_, "densify");
    finish_step(stats, std::move(out), *v.target, visible, start);
    stage_stop(timer, ctx_, "other");
    return stats;
  } catch (const OutOfDeviceMemory& e) {
    const std::string hint = mode_->out_of_memory_hint();
    if (hint.empty()) throw;
    throw OutOfDeviceMemory(std::string(e.what()) + " (" + hint + ")");
  }
}

EvalResult Trainer::Impl::evaluate() {
  EvalOptions options;
  options.background = config_.background;
  options.sh_degree = config_.sh_degree;
  if (config_.save_eval_images) options.comparison_dir = (fs::path(config_.out_dir) / "eval").string();
  options.lpips = config_.eval_lpips;
  options.lpips_weights = config_.lpips_weights;
  EvalResult r = mode_->evaluate(options);
  r.step = step_;
  r.gaussians = gaussian_count();
  return r;
}

GaussianSet Trainer::Impl::gaussians() { return mode_->gaussians(); }

void Trainer::Impl::save_ply(const std::string& path) {
  fs::create_directories(fs::path(path).parent_path());
  write_ply(path, gaussians());
}

void Trainer::Impl::save_checkpoint() {
  fs::create_directories(config_.out_dir);
  const std::string dir = (fs::path(config_.out_dir) / "checkpoint").string();
  mode_->save_checkpoint(dir, CheckpointInfo{step_, state_->scene_scale, dataset_fingerprint(*dataset_),
                                             mode_->checkpoint_splits()});
}

void Trainer::Impl::write_metrics(const EvalResult& r, double wall_seconds) const {
  gss::write_metrics((fs::path(config_.out_dir) / "metrics.json").string(), ctx_, r, wall_seconds);
}

void Trainer::Impl::open_train_log() {
  // train.csv holds one row per step. A resumed run keeps the rows up to its checkpoint and continues,
  // so the file reads as if the run had never stopped.
  fs::create_directories(config_.out_dir);
  const fs::path path = fs::path(config_.out_dir) / "train.csv";
  std::vector<std::string> kept;
  if (resumed_) {
    std::ifstream in(path);
    std::string line;
    while (std::getline(in, line)) {
      if (line.empty() || line[0] == 's') continue;  // header
      const int row_step = std::atoi(line.c_str());
      if (row_step > 0 && row_step <= step_) kept.push_back(line);
      if (row_step == step_) {
        std::istringstream fields(line);
        std::string field;
        for (int i = 0; i < 6 && std::getline(fields, field, ','); ++i) wall_before_ = std::atof(field.c_str());
      }
    }
  }
  train_log_ = std::make_unique<std::ofstream>(path, std::ios::trunc);
  *train_log_ << "step,loss,psnr,gaussians,device_bytes,seconds\n";
  for (const std::string& line : kept) *train_log_ << line << "\n";
  if (!*train_log_) throw Error("cannot write " + path.string());
}

void Trainer::Impl::log_step(const StepStats& s, double wall_seconds) {
  char row[160];
  std::snprintf(row, sizeof row, "%d,%.6f,%.4f,%u,%llu,%.3f\n", s.step, s.loss, s.psnr, s.gaussians,
                static_cast<unsigned long long>(s.device_bytes), wall_seconds);
  *train_log_ << row;
}

TrainOutcome Trainer::Impl::train(const TrainCallbacks& cb) {
  open_train_log();
  // The timeline records while this run lasts and is written on every way out (also after an error).
  std::unique_ptr<Timeline> timeline;
  if (!config_.timeline_path.empty()) {
    timeline = std::make_unique<Timeline>(std::max(config_.timeline_steps, 0));
    Timeline::set_active(timeline.get());
  }
  struct WriteTimeline {
    Timeline* t;
    const std::string& path;
    ~WriteTimeline() {
      if (!t) return;
      Timeline::set_active(nullptr);
      try {
        t->write_json(path);
      } catch (const std::exception& e) {
        log(LogLevel::error, e.what());
      }
    }
  } write_timeline{timeline.get(), config_.timeline_path};
  const auto start = std::chrono::steady_clock::now();
  auto wall = [&] { return wall_before_ + std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); };
  while (step_ < config_.iterations) {
    const StepStats s = step();
    log_step(s, wall());
    if (cb.on_step) cb.on_step(s);
    const bool periodic = config_.save_every > 0 && s.step % config_.save_every == 0 && s.step < config_.iterations;
    if (periodic) {
      train_log_->flush();
      save_ply((fs::path(config_.out_dir) / "ply" / ("step_" + std::to_string(s.step) + ".ply")).string());
      save_checkpoint();
    }
    if (cb.stop && cb.stop->load()) {
      train_log_->flush();
      if (!periodic) save_checkpoint();
      return TrainOutcome::interrupted;
    }
  }
  train_log_->flush();
  if (!*train_log_)
    throw Error("cannot write " + (fs::path(config_.out_dir) / "train.csv").string() + ": " + std::strerror(errno));
  save_ply((fs::path(config_.out_dir) / "point_cloud.ply").string());
  save_checkpoint();
  const EvalResult r = evaluate();
  if (cb.on_eval) cb.on_eval(r);
  write_metrics(r, wall());
  return TrainOutcome::finished;
}

}  // namespace gss
