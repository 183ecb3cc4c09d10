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

// ---- offload: the residency modes of issue 4 on a generated aerial-city capture ----

struct OffloadOptions {
  size_t gaussians = 1000000;
  int steps = 20, warmup = 5, stage_steps = 5;
  int width = 320, height = 240;
  int grid = 8;
  double extent = 400, altitude = 90, tilt = 30;
  int sh_degree = 3;
  std::string modes =
      "none,baseline,gsscale,gsscale-no-forwarding,gsscale-no-deferred,gsscale-no-split,gsscale-approx,gsscale-split";
  std::string device_budget;  // e.g. "2G": the trainer's device budget (TrainConfig::device_budget)
  std::string scene_dir;      // default: a fresh temp folder, removed at the end
  bool keep_scene = false;
  bool prime = true;  // run gsscale once untimed first, so PoCL's per-size kernel builds are cached
  // The thread schedule (docs/offload.md, "Thread schedule"): TrainConfig::host_threads and
  // host_idle_priority of every gsscale row (a mode's "+hN" / "+idle" suffix overrides them for its row),
  // PoCL's worker threads (POCL_MAX_PTHREAD_COUNT, for the whole process).
  int host_threads = 0;
  bool host_idle_priority = false;
  int device_threads = 0;
  // The "gsscale-schedules" row: one trainer, these schedules in turn step by step (each gets --steps
  // measured steps), so the machine's drift hits them alike. fwd / nofwd, hN (overlapped host Adam team),
  // sN (team of the host Adam applied in the step; default every core), idle (SCHED_IDLE).
  std::string schedules = "fwd:h2,nofwd,fwd,fwd:idle,nofwd:s1";
  std::string json;
};

std::string env_or_empty(const char* name) {
  const char* value = std::getenv(name);
  return value ? value : "";
}

std::string read_first_line(const char* path, const char* key = nullptr) {
  std::ifstream f(path);
  std::string line;
  while (std::getline(f, line))
    if (!key || line.rfind(key, 0) == 0) return key ? line.substr(line.find(':') + 2) : line;
  return "";
}

nlohmann::json run_offload_mode(const std::string& device, const std::string& scene, const OffloadOptions& o,
                                const std::string& mode_name) {
  // "gsscale+h1+idle": the mode, then the row's thread schedule (host Adam team 1, SCHED_IDLE); "+unordered"
  // keeps the points' order for the Gaussians' ids (TrainConfig::spatial_order false); "+nofwd" runs the host Adam
  // in the step (TrainConfig::forwarding false) in any gsscale mode.
  const std::string mode = mode_name.substr(0, mode_name.find('+'));
  gss::TrainConfig cfg;
  cfg.host_threads = o.host_threads;
  cfg.host_idle_priority = o.host_idle_priority;
  for (size_t at = mode_name.find('+'); at != std::string::npos;) {
    const size_t next = mode_name.find('+', at + 1);
    const std::string opt = mode_name.substr(at + 1, next == std::string::npos ? std::string::npos : next - at - 1);
    if (opt == "idle")
      cfg.host_idle_priority = true;
    else if (opt == "normal")
      cfg.host_idle_priority = false;
    else if (opt == "unordered")
      cfg.spatial_order = false;
    else if (opt == "nofwd")
      cfg.forwarding = false;
    else if (opt.size() > 1 && opt[0] == 'h' && opt.find_first_not_of("0123456789", 1) == std::string::npos)
      cfg.host_threads = std::stoi(opt.substr(1));
    else
      throw gss::InputError("mode '" + mode_name + "': unknown suffix '+" + opt + "' (+hN, +idle, +normal, +unordered, +nofwd)");
    at = next;
  }
  cfg.data_dir = scene;
  cfg.out_dir = scene + "/out-" + mode;
  cfg.iterations = o.warmup + o.steps + o.stage_steps;
  cfg.test_every = 0;
  cfg.sh_degree = o.sh_degree;
  cfg.sh_degree_interval = 1;  // full SH degree from step 3 on: the steady state of a long run
  cfg.densify.refine_start = 1 << 30;
  cfg.densify.refine_stop = 0;  // densification and opacity resets off
  cfg.densify.reset_every = 1 << 30;
  cfg.offload = mode == "none"       ? gss::TrainConfig::Offload::none
                : mode == "baseline" ? gss::TrainConfig::Offload::baseline
                                     : gss::TrainConfig::Offload::gsscale;
  // The scene's views see ~7% of the Gaussians, under the default 0.3: "gsscale-split" lowers the threshold
  // so every view is rendered in two parts (the cost of splitting); "gsscale-no-split" turns it off.
  if (mode == "gsscale-split") cfg.split_threshold = 0.05f;
  if (mode == "gsscale-no-split") cfg.split_threshold = 0.f;
  if (!o.device_budget.empty()) cfg.device_budget = gss::parse_bytes(o.device_budget);
  if (mode == "gsscale-no-forwarding") cfg.forwarding = false;
  struct Schedule {
    std::string name;
    bool forwarding = true, idle = false;
    int host_threads = 0, serial_threads = 0;
    std::vector<double> ms;
    std::vector<uint32_t> visible;
    double host_s = 0, hidden_s = 0;
    int calls = 0;
  };
  std::vector<Schedule> schedules;
  if (mode == "gsscale-schedules") {
    std::stringstream ss(o.schedules);
    std::string item;
    while (std::getline(ss, item, ',')) {
      Schedule sc;
      sc.name = item;
      std::stringstream parts(item);
      std::string p;
      while (std::getline(parts, p, ':')) {
        if (p == "fwd")
          sc.forwarding = true;
        else if (p == "nofwd")
          sc.forwarding = false;
        else if (p == "idle")
          sc.idle = true;
        else if (p.size() > 1 && (p[0] == 'h' || p[0] == 's') && p.find_first_not_of("0123456789", 1) == std::string::npos)
          (p[0] == 'h' ? sc.host_threads : sc.serial_threads) = std::stoi(p.substr(1));
        else
          throw gss::InputError("--schedules: unknown part '" + p + "' in '" + item + "'");
      }
      schedules.push_back(sc);
    }
    if (schedules.empty()) throw gss::InputError("--schedules: none given");
  }
  cfg.deferred = mode == "gsscale-no-deferred" ? gss::DeferredMode::dense
                 : mode == "gsscale-approx"    ? gss::DeferredMode::approx
                                               : gss::DeferredMode::exact;

  nlohmann::json row;
  row["mode"] = mode_name;
  row["triad_gbps"] = gss::bench::triad_gbps();
  // "gsscale-brute-cull": gsscale with the brute-force cull (every Gaussian projected each step) instead of
  // the spatial index; the trainer reads GSS_CULL_INDEX when it is built.
  struct CullEnv {
    bool set = false, had = false;
    std::string before;
    ~CullEnv() {
      if (!set) return;
      if (had)
        setenv("GSS_CULL_INDEX", before.c_str(), 1);
      else
        unsetenv("GSS_CULL_INDEX");
    }
  } cull_env;
  if (mode == "gsscale-brute-cull") {
    const char* v = std::getenv("GSS_CULL_INDEX");
    cull_env.had = v != nullptr;
    if (v) cull_env.before = v;
    cull_env.set = true;
    setenv("GSS_CULL_INDEX", "0", 1);
  }
  const bool gsscale_row = mode.rfind("gsscale", 0) == 0;
  if (gsscale_row) {
    const char* v = std::getenv("GSS_CULL_INDEX");
    row["cull_index"] = !(v && std::string(v) == "0");
  }

  gss::Context ctx(device);
  const auto t_init = Clock::now();
  gss::HostAdamTraffic traffic;  // before the trainer, which may still count into it as it is destroyed
  std::unique_ptr<gss::Trainer> owned;
  try {
    owned = std::make_unique<gss::Trainer>(ctx, cfg);
  } catch (const gss::OutOfDeviceMemory& e) {  // the resident part alone does not fit the budget
    row["error"] = e.what();
    std::printf("  %-22s FAILED: %s\n", mode.c_str(), e.what());
    return row;
  }
  gss::Trainer& trainer = *owned;
  trainer.impl().set_host_adam_traffic(&traffic);
  row["init_s"] = ms_since(t_init) * 1e-3;
  if (gsscale_row) {
    const gss::HostThreadSplit split = trainer.impl().host_thread_split();
    row["thread_split"] = {{"cores", split.cores},
                           {"device_threads", split.device_threads},
                           {"host_adam_threads_overlapped", split.overlap},
                           {"host_adam_threads_serial", split.serial},
                           {"host_idle_priority", split.idle_priority}};
  }
  row["num_gaussians"] = trainer.gaussian_count();
  row["peak_device_bytes_init"] = ctx.ledger().peak(gss::Residency::device);
  if (cfg.device_budget > 0) row["device_budget_bytes"] = cfg.device_budget;
  try {
    for (int i = 0; i < o.warmup; ++i) trainer.step();
    ctx.ledger().reset_peaks();
    traffic.clear();
    std::vector<double> step_ms;
    double visible = 0, parts = 0, loss_first = 0, loss_last = 0;
    // gsscale-schedules: blocks of 3 steps per schedule, the first of each block not counted (a forwarding
    // step leaves its host Adam to the next step, so the step after a change runs the other schedule's).
    const int per_block = 3;
    const int blocks = (o.steps + per_block - 2) / (per_block - 1);
    const int measured_steps = schedules.empty() ? o.steps : blocks * per_block * int(schedules.size());
    for (int i = 0; i < measured_steps; ++i) {
      Schedule* sc = schedules.empty() ? nullptr : &schedules[size_t(i / per_block) % schedules.size()];
      const gss::HostAdamTraffic before = traffic;
      if (sc) trainer.impl().set_host_schedule(sc->forwarding, sc->host_threads, sc->idle, sc->serial_threads);
      const gss::StepStats s = trainer.step();
      if (sc && i % per_block > 0) {
        sc->ms.push_back(s.seconds * 1e3);
        sc->visible.push_back(s.visible);
        sc->calls += traffic.calls - before.calls;
        sc->host_s += traffic.seconds - before.seconds;
        sc->hidden_s += traffic.hidden_seconds - before.hidden_seconds;
      }
      step_ms.push_back(s.seconds * 1e3);
      visible += double(s.visible) / double(std::max<uint32_t>(s.gaussians, 1));
      parts += s.parts;
      (i == 0 ? loss_first : loss_last) = s.loss;
    }
    const gss::HostAdamTraffic measured = traffic;
    if (!schedules.empty()) {
      nlohmann::json list = nlohmann::json::array();
      std::printf("  %s, step by step in turn:\n", mode.c_str());
      for (const Schedule& sc : schedules) {
        trainer.impl().set_host_schedule(sc.forwarding, sc.host_threads, sc.idle, sc.serial_threads);
        const gss::HostThreadSplit split = trainer.impl().host_thread_split();
        const double host_ms = sc.calls > 0 ? sc.host_s * 1e3 / sc.calls : 0.0;
        const double overlap = sc.host_s > 0 ? sc.hidden_s / sc.host_s : 0.0;
        list.push_back({{"schedule", sc.name},
                        {"forwarding", sc.forwarding},
                        {"thread_split",
                         {{"cores", split.cores},
                          {"device_threads", split.device_threads},
                          {"host_adam_threads_overlapped", split.overlap},
                          {"host_adam_threads_serial", split.serial},
                          {"host_idle_priority", split.idle_priority}}},
                        {"ms_per_step", median(sc.ms)},
                        {"ms_per_step_all", sc.ms},
                        {"visible_all", sc.visible},
                        {"host_adam_ms", host_ms},
                        {"overlap_fraction", overlap}});
        std::printf("    %-16s %8.1f ms/step  host Adam %.1f ms (%.0f%% hidden)  [device %d + host Adam %d%s / %d in the "
                    "step, of %d cores]\n",
                    sc.name.c_str(), median(sc.ms), host_ms, 100 * overlap, split.device_threads, split.overlap,
                    split.idle_priority ? " idle" : "", split.serial, split.cores);
      }
      row["schedules"] = list;
      trainer.impl().set_host_schedule(cfg.forwarding, cfg.host_threads, cfg.host_idle_priority, 0);
    }
    row["peak_device_bytes"] = ctx.ledger().peak(gss::Residency::device);
    row["peak_mapped_host_bytes"] = ctx.ledger().peak(gss::Residency::mapped_host);
    nlohmann::json holders = nlohmann::json::array();
    for (const auto& h : ctx.ledger().peak_holders(gss::Residency::device)) {
      if (holders.size() >= 8) break;
      holders.push_back({{"owner", h.owner}, {"bytes", h.bytes}});
    }
    row["peak_device_holders"] = holders;
    row["ms_per_step"] = median(step_ms);
    row["ms_per_step_all"] = step_ms;
    row["visible_fraction"] = visible / measured_steps;
    row["parts_per_step"] = parts / measured_steps;
    row["loss_first"] = loss_first;
    row["loss_last"] = loss_last;
    if (measured.calls > 0) {
      row["host_adam_gbps"] = double(measured.bytes) / measured.seconds * 1e-9;
      row["host_adam_ms_per_step"] = measured.seconds * 1e3 / measured.calls;
      row["host_adam_ms"] = measured.seconds * 1e3 / measured.calls;
      // The share of the host Adam that ran while the step's main thread drove the device (forwarding).
      row["overlap_fraction"] = measured.seconds > 0 ? measured.hidden_seconds / measured.seconds : 0.0;
      row["host_adam_bytes_per_step"] = measured.bytes / uint64_t(measured.calls);
      row["host_adam_rows_per_step"] = {{"touched", measured.touched_rows / uint64_t(measured.calls)},
                                        {"forced", measured.forced_rows / uint64_t(measured.calls)},
                                        {"moved", measured.moved_rows / uint64_t(measured.calls)}};
      row["host_adam_row_moves_per_step"] = measured.row_moves / uint64_t(measured.calls);
    } else {
      row["host_adam_gbps"] = nullptr;  // no host Adam in this mode
    }

    // Per-stage times in separate steps: every stage waits for the device, so these steps are slower.
    gss::StageTimer timer;
    std::map<std::string, std::vector<double>> stage_ms;
    std::vector<double> timed_ms;
    traffic.clear();
    for (int i = 0; i < o.stage_steps; ++i) {
      timer.clear();
      trainer.impl().set_stage_timer(&timer);
      const gss::StepStats s = trainer.step();
      trainer.impl().set_stage_timer(nullptr);
      timed_ms.push_back(s.seconds * 1e3);
      for (const auto& [name, ms] : timer.ms()) stage_ms[name].push_back(ms);
    }
    nlohmann::json stages = nlohmann::json::object();
    for (const char* name : {"cull", "gather", "render", "loss", "backward", "adam", "host"}) stages[name] = 0.0;
    for (const auto& [name, v] : stage_ms) stages[name] = median(v);
    if (traffic.calls > 0) stages["host_adam"] = traffic.seconds * 1e3 / traffic.calls;
    row["stages"] = stages;
    row["ms_per_step_stage_timed"] = median(timed_ms);
    if (gsscale_row) {
      // The view's cull (stage "cull") and the index's refit after the geometry Adam ("cull_refit", 0 with
      // the brute force), from the stage-timed steps; shares of those steps' median.
      const double step = row["ms_per_step_stage_timed"].get<double>();
      const double cull = stages["cull"].get<double>();
      const double refit = stages.contains("cull_refit") ? stages["cull_refit"].get<double>() : 0.0;
      row["cull_ms"] = cull;
      row["cull_refit_ms"] = refit;
      row["cull_share"] = step > 0 ? cull / step : 0.0;
      row["cull_and_refit_share"] = step > 0 ? (cull + refit) / step : 0.0;
    }
  } catch (const gss::OutOfDeviceMemory& e) {
    row["error"] = e.what();
    row["peak_device_bytes"] = ctx.ledger().peak(gss::Residency::device);
  }
  std::printf("  %-22s", mode_name.c_str());
  if (row.contains("thread_split"))
    std::printf(" [device %d + host Adam %d%s of %d cores]", row["thread_split"]["device_threads"].get<int>(),
                row["thread_split"]["host_adam_threads_overlapped"].get<int>(),
                row["thread_split"]["host_idle_priority"].get<bool>() ? " idle" : "", row["thread_split"]["cores"].get<int>());
  if (row.contains("error")) {
    std::printf(" FAILED: %s\n", row["error"].get<std::string>().c_str());
  } else {
    std::printf(" %8.1f ms/step  peak device %s  visible %.3f", row["ms_per_step"].get<double>(),
                gss::format_bytes(row["peak_device_bytes"].get<uint64_t>()).c_str(),
                row["visible_fraction"].get<double>());
    if (!row["host_adam_gbps"].is_null())
      std::printf("  host Adam %.2f GB/s (%.1f ms, %.0f%% hidden)", row["host_adam_gbps"].get<double>(),
                  row["host_adam_ms_per_step"].get<double>(), 100.0 * row["overlap_fraction"].get<double>());
    if (row.contains("cull_ms"))
      std::printf("  cull %.1f ms + refit %.1f ms (%.1f%% of the step)", row["cull_ms"].get<double>(),
                  row["cull_refit_ms"].get<double>(), 100.0 * row["cull_and_refit_share"].get<double>());
    std::printf("  triad %.2f GB/s\n", row["triad_gbps"].get<double>());
    std::printf("    stages:");
    for (const auto& [name, ms] : row["stages"].items()) std::printf(" %s %.1f", name.c_str(), ms.get<double>());
    std::printf("\n");
  }
  std::fflush(stdout);
  return row;
}

void run_offload(const std::string& device, const OffloadOptions& o) {
  namespace fs = std::filesystem;
  // As gsscale-train does for the offload modes: one generic PoCL build per kernel instead of one per
  // launch size (set before the first OpenCL call; every row runs with the same setting).
  setenv("POCL_WORK_GROUP_SPECIALIZATION", "0", 0);
  gss::app::set_cpu_device_threads(o.device_threads);
  if (o.steps < 1 || o.warmup < 0 || o.stage_steps < 0) throw gss::InputError("bad --steps/--warmup/--stage-steps");
  std::vector<std::string> modes;
  {
    std::stringstream ss(o.modes);
    std::string m;
    const std::vector<std::string> known = {"none",
                                            "baseline",
                                            "gsscale",
                                            "gsscale-no-forwarding",
                                            "gsscale-no-deferred",
                                            "gsscale-no-split",
                                            "gsscale-split",
                                            "gsscale-approx",
                                            "gsscale-brute-cull",
                                            "gsscale-schedules"};
    while (std::getline(ss, m, ',')) {
      if (std::find(known.begin(), known.end(), m.substr(0, m.find('+'))) == known.end()) throw gss::InputError("unknown mode '" + m + "'");
      modes.push_back(m);
    }
  }
  std::string scene = o.scene_dir;
  bool remove = false;
  if (scene.empty()) {
    std::string tmpl = (fs::temp_directory_path() / "gss-offload-XXXXXX").string();
    if (!mkdtemp(tmpl.data())) throw gss::Error("cannot create a temp folder for the scene");
    scene = tmpl;
    remove = !o.keep_scene;
  }
  nlohmann::json j;
  gss::bench::CitySceneInfo info;
  if (!fs::exists(fs::path(scene) / "sparse" / "0")) {
    gss::bench::CitySceneOptions so;
    so.points = o.gaussians;
    so.width = o.width, so.height = o.height;
    so.grid = o.grid;
    so.extent = o.extent;
    so.altitude = o.altitude;
    so.tilt_deg = o.tilt;
    info = gss::bench::write_city_scene(scene, so);
    std::printf("scene: %zu points, %d views %dx%d, written in %.1f s to %s; points projecting into a view: "
                "%.3f (min %.3f, max %.3f)\n",
                info.points, info.views, o.width, o.height, info.seconds, scene.c_str(),
                info.mean_projected_fraction, info.min_projected_fraction, info.max_projected_fraction);
    j["scene"] = {{"kind", "aerial city: ground + box buildings, oblique camera grid"},
                  {"points", info.points},
                  {"views", info.views},
                  {"width", o.width},
                  {"height", o.height},
                  {"extent", o.extent},
                  {"altitude", o.altitude},
                  {"tilt_deg", o.tilt},
                  {"generate_s", info.seconds},
                  {"projected_fraction_mean", info.mean_projected_fraction},
                  {"projected_fraction_min", info.min_projected_fraction},
                  {"projected_fraction_max", info.max_projected_fraction}};
  }
  std::fflush(stdout);
  const std::string load_before = read_first_line("/proc/loadavg");
  nlohmann::json runs = nlohmann::json::array();
  std::string label;
  if (o.prime && std::any_of(modes.begin(), modes.end(), [](const std::string& m) { return m != "none"; })) {
    // PoCL specializes each kernel on its launch size; in gsscale the visible count changes every view, so
    // a first run builds kernels in most steps. The same views come back in the same order in every run,
    // so one untimed pass primes PoCL's kernel cache for all the gsscale rows.
    std::printf("priming pass (gsscale, cold PoCL kernel cache for the visible-subset sizes):\n");
    nlohmann::json prime = run_offload_mode(device, scene, o, "gsscale");
    prime["mode"] = "gsscale (priming pass)";
    j["prime"] = prime;
    // The parts of split views are other launch sizes again.
    if (std::find(modes.begin(), modes.end(), "gsscale-split") != modes.end()) {
      nlohmann::json prime_split = run_offload_mode(device, scene, o, "gsscale-split");
      prime_split["mode"] = "gsscale-split (priming pass)";
      j["prime_split"] = prime_split;
    }
  }
  for (const std::string& mode : modes) runs.push_back(run_offload_mode(device, scene, o, mode));
  {
    gss::Context ctx(device);
    label = ctx.device().label;
  }
  j["runs"] = runs;
  j["steps"] = {{"warmup", o.warmup}, {"measured", o.steps}, {"stage_timed", o.stage_steps}};
  j["sh_degree"] = o.sh_degree;
  j["machine"] = {{"device", label},
                  {"cpu", read_first_line("/proc/cpuinfo", "model name")},
                  {"hardware_threads", std::thread::hardware_concurrency()},
                  {"omp_max_threads", omp_get_max_threads()},
                  {"omp_wait_policy", env_or_empty("OMP_WAIT_POLICY")},
                  {"pocl_max_pthread_count", env_or_empty("POCL_MAX_PTHREAD_COUNT")},
                  {"loadavg_before", load_before},
                  {"loadavg_after", read_first_line("/proc/loadavg")}};
  j["host_adam_bytes"] =
      "per tensor (opacity w=1, SH w=3K): moved rows * w * 4 B * 3 arrays * 2 (read+write) + touched rows * w * 4 "
      "(gradients); once for both: touched * 4 (ids) + rows * 2 (their shared skip counters); moved = touched + "
      "forced (deferred) or all rows (dense); seconds inside HostAdam::step only; overlap_fraction = the part of "
      "those seconds before the step waited for the host Adam thread / seconds";
  write_json(o.json, j);
  if (remove) fs::remove_all(scene);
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

  OffloadOptions oo;
  CLI::App* offload = app.add_subcommand("offload", "train a generated aerial-city capture in each residency mode");
  offload->add_option("--gaussians", oo.gaussians, "SfM points = Gaussians")->capture_default_str();
  offload->add_option("--steps", oo.steps, "measured steps per mode (median reported)")->capture_default_str();
  offload->add_option("--warmup", oo.warmup, "warm-up steps per mode")->capture_default_str();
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
  offload->add_option("--json", oo.json, "write the figures here");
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
      j["machine"] = {{"cpu", read_first_line("/proc/cpuinfo", "model name")},
                      {"hardware_threads", std::thread::hardware_concurrency()},
                      {"omp_max_threads", omp_get_max_threads()},
                      {"omp_wait_policy", env_or_empty("OMP_WAIT_POLICY")},
                      {"loadavg_after", read_first_line("/proc/loadavg")}};
      write_json(host_adam_json, j);
    }
    if (offload->parsed()) run_offload(device, oo);
    if (raster->parsed()) run_raster(device, ro);
    if (limit->parsed()) run_limit_command(device, k, limit_repeats, limit_json);
  });
}
