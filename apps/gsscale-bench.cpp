// gsscale-bench: per-stage timings of the render pipeline and the same-run ceiling they are compared with.
//   gsscale-bench raster [--ply FILE] [--gaussians N] [--width W --height H] [--json FILE]
//   gsscale-bench limit [--k K] [--json FILE]
//   gsscale-bench offload [--gaussians N] [--steps S] [--width W --height H] [--device-budget B] --json FILE
//       [--host-threads N] [--host-idle-priority] [--device-threads N] [--schedules fwd,nofwd:s1,...]
//       (modes take +hN / +idle / +unordered / +nofwd suffixes; gsscale-schedules runs the --schedules in turn in one trainer)
//   gsscale-bench host-adam [--rows N] [--touched F] [--run-length L] [--modes dense,exact,approx] [--precision P] [--json FILE]
//   gsscale-bench device-adam [--rows N] [--visible F] [--run-length L] [--repeats R] [--json FILE]
// Every figure is a median over repeats after a warm-up. The machine this runs on is shared, so the raster
// subcommand also runs the ceiling loop in the same process: only ratios measured together mean much.
#include <omp.h>
#include <stdlib.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "app_common.h"
#include "bench_device_adam.h"
#include "bench_host_adam.h"
#include "bench_machine.h"
#include "bench_offload.h"
#include "bench_offload_scene.h"
#include "bench_stream.h"
#include "devtools/kernels.h"
#include "gsscale/errors.h"
#include "gsscale/ledger.h"
#include "gsscale/orbit.h"
#include "gsscale/ply.h"
#include "gsscale/procedural.h"
#include "render/renderer.h"
#include "render/stage_timer.h"
#include "train/trainer.h"

namespace {

using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t0) { return std::chrono::duration<double, std::milli>(Clock::now() - t0).count(); }

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t h = v.size() / 2;
  return v.size() % 2 ? v[h] : 0.5 * (v[h - 1] + v[h]);
}

struct LimitResult {
  int k = 0;
  double ms = 0;           // median kernel time
  double pairs_per_s = 0;  // pixels * k / seconds
};

// The idealized ceiling (cl/devtools/raster_limit.cl) on 640x416 pixels with the reference tool's synthetic
// Gaussians (shared/bench/raster_limit.cpp): same seed and distributions, so figures are comparable.
LimitResult run_limit(gss::Context& ctx, int k, int repeats) {
  if (k <= 0) throw gss::InputError("--k must be positive, got " + std::to_string(k));
  constexpr int W = 640, H = 416, tiles_x = W / gss::kTileSize, tiles_y = H / gss::kTileSize;
  const size_t count = size_t(tiles_x) * tiles_y * size_t(k);
  std::vector<cl_float4> xy_ab(count), c_rest(count);
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(0, 1);
  for (int t = 0; t < tiles_x * tiles_y; ++t) {
    const float x0 = float((t % tiles_x) * gss::kTileSize), y0 = float((t / tiles_x) * gss::kTileSize);
    for (int i = 0; i < k; ++i) {
      // Written out in order: the generator calls must happen in the reference tool's sequence.
      const float sx = 2 + 6 * u(rng);
      const float x = x0 + 16 * u(rng);
      const float y = y0 + 16 * u(rng);
      xy_ab[size_t(t) * k + i] = {{x, y, 1 / (sx * sx), 0.f}};
      const float opacity = 0.3f * u(rng);
      const float red = u(rng);
      const float green = u(rng);
      c_rest[size_t(t) * k + i] = {{1 / (sx * sx), opacity, red, green}};
    }
  }
  gss::Buffer a = gss::make_buffer(ctx, "bench", xy_ab), b = gss::make_buffer(ctx, "bench", c_rest);
  gss::Buffer out(ctx, "bench", size_t(W) * H * sizeof(float));
  gss::devtools::register_kernels();
  cl_kernel kern = ctx.impl().kernel("devtools/raster_limit.cl", "raster_limit");
  gss::set_kernel_args(kern, a.mem(), b.mem(), cl_int(k), cl_int(W), out.mem());
  const size_t global[2] = {W, H}, local[2] = {gss::kTileSize, gss::kTileSize};
  std::vector<double> times;
  for (int rep = -1; rep < repeats; ++rep) {  // rep -1: warm-up (program build, first touch)
    const auto t0 = Clock::now();
    gss::enqueue_kernel(ctx.compute_queue(), kern, "raster_limit", 2, global, local);
    ctx.finish();
    if (rep >= 0) times.push_back(ms_since(t0));
  }
  LimitResult r;
  r.k = k;
  r.ms = median(times);
  r.pairs_per_s = double(W) * H * k / (r.ms * 1e-3);
  return r;
}

// Written to a temporary file beside `path`, then renamed over it: a failed run leaves no half-written JSON.
void write_json(const std::string& path, const nlohmann::json& j) {
  if (path.empty()) return;
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp);
    if (!(f << j.dump(2) << "\n")) throw gss::Error("cannot write " + tmp);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw gss::Error("cannot rename " + tmp + " to " + path);
}

struct RasterOptions {
  std::string ply;
  size_t gaussians = 100000;
  int width = 648, height = 420;
  int repeats = 7;
  int k = 128;
  std::string json;
};

void run_raster(const std::string& device, const RasterOptions& o) {
  if (o.width <= 0 || o.height <= 0) throw gss::InputError("image size must be positive");
  if (o.repeats < 1) throw gss::InputError("--repeats must be at least 1");
  const gss::GaussianSet set = o.ply.empty() ? gss::make_random_scene(o.gaussians, 3, 7) : gss::read_ply(o.ply);
  const gss::Camera cam = gss::orbit_cameras(gss::scene_bounds(set), 1, o.width, o.height, 60.f)[0];

  gss::Context ctx(device);
  const gss::SceneBuffers scene = gss::upload_scene_buffers(ctx, set);
  const gss::RenderSettings settings;
  // A fixed, dense cotangent on the image: every pixel's backward does full work.
  std::vector<float> v_render_host(size_t(o.width) * o.height * 3);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  for (float& v : v_render_host) v = u(rng);
  const gss::Buffer v_render = gss::make_buffer(ctx, "bench", v_render_host);

  std::map<std::string, std::vector<double>> stage_ms;
  std::vector<double> fwd_ms, bwd_ms;
  uint32_t intersections = 0;
  gss::StageTimer timer;
  for (int rep = -1; rep < o.repeats; ++rep) {  // rep -1: warm-up (program builds, allocations)
    timer.clear();
    ctx.finish();
    auto t0 = Clock::now();
    const gss::Frame frame = gss::render_forward(ctx, scene, cam, settings, &timer);
    const double f = ms_since(t0);
    t0 = Clock::now();
    const gss::SceneGrads grads = gss::render_backward(ctx, scene, frame, v_render, nullptr, nullptr, &timer);
    const double b = ms_since(t0);
    intersections = frame.bins.n_isects;
    if (rep < 0) continue;
    fwd_ms.push_back(f);
    bwd_ms.push_back(b);
    for (const auto& [name, ms] : timer.ms()) stage_ms[name].push_back(ms);
  }
  // After the pipeline, so its figures are not taken while the limit loop's buffers are resident.
  const LimitResult limit = run_limit(ctx, o.k, o.repeats);

  nlohmann::json stages = nlohmann::json::object();
  for (const auto& [name, v] : stage_ms) stages[name] = median(v);
  const double raster_fwd_ms = stages.value("raster_fwd", 0.0);
  const double pairs_per_s = raster_fwd_ms > 0 ? double(intersections) * 256 / (raster_fwd_ms * 1e-3) : 0.0;
  nlohmann::json j;
  j["device"] = ctx.device().label;
  j["scene"] = o.ply.empty() ? "procedural random " + std::to_string(o.gaussians) : o.ply;
  j["gaussians"] = scene.n;
  j["width"] = o.width;
  j["height"] = o.height;
  j["repeats"] = o.repeats;
  j["intersections"] = intersections;
  j["fwd_ms"] = median(fwd_ms);
  j["bwd_ms"] = median(bwd_ms);
  j["fwd_bwd_per_s"] = 1000.0 / (median(fwd_ms) + median(bwd_ms));
  j["stages"] = stages;
  j["tile_pairs_per_s"] = pairs_per_s;
  j["limit_k"] = limit.k;
  j["limit_pairs_per_s"] = limit.pairs_per_s;
  j["raster_vs_limit"] = limit.pairs_per_s > 0 ? pairs_per_s / limit.pairs_per_s : 0.0;
  j["bwd_vs_fwd_raster"] = raster_fwd_ms > 0 ? stages.value("raster_bwd", 0.0) / raster_fwd_ms : 0.0;

  std::printf("%s, %u Gaussians, %dx%d, %u intersections, median of %d\n", ctx.device().label.c_str(), scene.n,
              o.width, o.height, intersections, o.repeats);
  for (const auto& [name, ms] : stages.items()) std::printf("  %-16s %9.2f ms\n", name.c_str(), ms.get<double>());
  std::printf("  forward %.2f ms, backward %.2f ms, %.2f fwd+bwd/s\n", median(fwd_ms), median(bwd_ms),
              j["fwd_bwd_per_s"].get<double>());
  std::printf("  raster forward %.3g tile pairs/s; limit loop (K=%d) %.3g pairs/s; ratio %.2f\n", pairs_per_s,
              limit.k, limit.pairs_per_s, j["raster_vs_limit"].get<double>());
  std::printf("  raster backward / forward %.2f\n", j["bwd_vs_fwd_raster"].get<double>());
  write_json(o.json, j);
}

void run_limit_command(const std::string& device, int k, int repeats, const std::string& json) {
  gss::Context ctx(device);
  const LimitResult r = run_limit(ctx, k, repeats);
  std::printf("%s: limit loop K=%d, 640x416: %.2f ms, %.3g pairs/s\n", ctx.device().label.c_str(), r.k, r.ms,
              r.pairs_per_s);
  nlohmann::json j;
  j["device"] = ctx.device().label;
  j["k"] = r.k;
  j["width"] = 640;
  j["height"] = 416;
  j["ms"] = r.ms;
  j["limit_pairs_per_s"] = r.pairs_per_s;
  write_json(json, j);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Benchmark the render pipeline's stages against the raster ceiling", "gsscale-bench");
  app.require_subcommand(1);
  std::string device;
  gss::app::add_device_option(app, device);

  RasterOptions ro;
  CLI::App* raster = app.add_subcommand("raster", "time each stage of a forward + backward render");
  raster->add_option("--ply", ro.ply, "Inria-layout PLY to render (default: procedural random scene)");
  raster->add_option("--gaussians", ro.gaussians, "procedural scene size")->capture_default_str();
  raster->add_option("--width", ro.width, "image width")->capture_default_str();
  raster->add_option("--height", ro.height, "image height")->capture_default_str();
  raster->add_option("--repeats", ro.repeats, "timed repeats after one warm-up (median reported)")
      ->capture_default_str();
  raster->add_option("--k", ro.k, "Gaussians per tile in the same-run limit loop")->capture_default_str();
  raster->add_option("--json", ro.json, "write the figures here");

  int k = 128, limit_repeats = 7;
  std::string limit_json;
  CLI::App* limit = app.add_subcommand("limit", "time the idealized raster ceiling loop");
  limit->add_option("--k", k, "Gaussians composited per tile")->capture_default_str();
  limit->add_option("--repeats", limit_repeats, "timed repeats after one warm-up")->capture_default_str();
  limit->add_option("--json", limit_json, "write the figures here");

  gss::bench::OffloadOptions oo;
  std::string oo_json;
  CLI::App* offload = app.add_subcommand("offload", "train a generated aerial-city capture in each residency mode");
  offload->add_option("--gaussians", oo.gaussians, "SfM points = Gaussians")->capture_default_str();
  offload->add_option("--steps", oo.steps, "measured steps per mode (median reported)")->capture_default_str();
  offload->add_option("--warmup", oo.warmup, "warm-up steps per mode")->capture_default_str();
  offload
      ->add_option("--interleave", oo.interleave,
                   "measured steps per turn, the modes taking turns (0: each mode's steps in one go, one mode "
                   "after the other)")
      ->capture_default_str();
  offload->add_option("--stage-steps", oo.stage_steps, "extra steps with per-stage device waits")
      ->capture_default_str();
  offload->add_option("--width", oo.width, "image width")->capture_default_str();
  offload->add_option("--height", oo.height, "image height")->capture_default_str();
  offload->add_option("--grid", oo.grid, "cameras per side of the aerial grid")->capture_default_str();
  offload
      ->add_option("--extent", oo.extent,
                   "side of the square city (scene units): more Gaussians over a larger "
                   "city keep each view's visible count")
      ->capture_default_str();
  offload->add_option("--altitude", oo.altitude, "camera height over the ground")->capture_default_str();
  offload->add_option("--tilt", oo.tilt, "camera tilt from nadir, degrees")->capture_default_str();
  offload->add_option("--sh-degree", oo.sh_degree, "SH degree")->capture_default_str();
  offload->add_option("--modes", oo.modes, "comma-separated modes")->capture_default_str();
  offload->add_option("--device-budget", oo.device_budget, "ledger device budget (e.g. 2G), set after init");
  offload->add_option("--scene", oo.scene_dir, "scene folder: reused if it holds sparse/0, else written there");
  offload->add_flag("--keep-scene", oo.keep_scene, "keep the temp scene folder");
  offload->add_flag("!--no-prime", oo.prime, "skip the untimed gsscale pass that warms PoCL's kernel cache");
  offload->add_option("--json", oo_json, "write the figures here");
  offload->add_option("--host-threads", oo.host_threads,
                      "host Adam threads while overlapped (TrainConfig::host_threads; 0 = from the cores)")
      ->capture_default_str();
  offload->add_flag("--host-idle-priority", oo.host_idle_priority, "overlapped host Adam at SCHED_IDLE");
  offload->add_option("--schedules", oo.schedules,
                      "gsscale-schedules row: schedules taken in turn step by step (fwd|nofwd[:hN][:sN][:idle], "
                      "comma-separated)")
      ->capture_default_str();
  offload->add_option("--device-threads", oo.device_threads,
                      "PoCL worker threads (POCL_MAX_PTHREAD_COUNT; 0 = PoCL's default)")
      ->capture_default_str();

  gss::bench::HostAdamBenchOptions ho;
  std::string host_adam_json;
  CLI::App* host_adam = app.add_subcommand("host-adam", "time the host Adam alone against the triad and a memory floor");
  host_adam->add_option("--rows", ho.rows, "Gaussians (rows of each tensor)")->capture_default_str();
  host_adam->add_option("--touched", ho.touched, "fraction of rows with a gradient per step")->capture_default_str();
  host_adam->add_option("--run-length", ho.run_length,
                        "touched rows come in runs of this many consecutive ids (1: scattered)")
      ->capture_default_str();
  host_adam->add_option("--steps", ho.steps, "measured steps per mode")->capture_default_str();
  host_adam->add_option("--warmup", ho.warmup, "steps before (the skip counters settle)")->capture_default_str();
  host_adam->add_option("--sh-degree", ho.sh_degree, "SH degree (SH rows of 3 (d+1)^2 floats)")->capture_default_str();
  host_adam->add_option("--modes", ho.modes, "comma-separated: dense, exact, approx")->capture_default_str();
  host_adam->add_option("--precision", ho.precision, "moment storage: fp32, fp16, bf16")->capture_default_str();
  host_adam->add_option("--json", host_adam_json, "write the figures here");

  gss::bench::DeviceAdamBenchOptions dao;
  std::string device_adam_json;
  CLI::App* device_adam = app.add_subcommand("device-adam", "time the device Adam kernels alone against the triad");
  device_adam->add_option("--rows", dao.rows, "Gaussians (rows of each tensor)")->capture_default_str();
  device_adam->add_option("--visible", dao.visible, "fraction of rows with a geometry gradient")->capture_default_str();
  device_adam->add_option("--run-length", dao.run_length,
                          "visible rows come in runs of this many consecutive ids (1: scattered)")
      ->capture_default_str();
  device_adam->add_option("--repeats", dao.repeats, "timed steps (median)")->capture_default_str();
  device_adam->add_option("--json", device_adam_json, "write the figures here");

  return gss::app::run(app, argc, argv, [&] {
    if (device_adam->parsed()) write_json(device_adam_json, gss::bench::run_device_adam_bench(device, dao));
    if (host_adam->parsed()) {
      nlohmann::json j = gss::bench::run_host_adam_bench(device, ho);
      j["machine"] = gss::bench::machine_json();
      write_json(host_adam_json, j);
    }
    if (offload->parsed()) write_json(oo_json, gss::bench::run_offload_bench(device, oo));
    if (raster->parsed()) run_raster(device, ro);
    if (limit->parsed()) run_limit_command(device, k, limit_repeats, limit_json);
  });
}
