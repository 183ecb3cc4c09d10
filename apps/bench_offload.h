// `gsscale-bench offload`: the residency modes (issue 4) trained on a generated aerial-city capture
// (bench_offload_scene.h), per mode ms/step, peak device bytes, the host Adam's bandwidth and overlap, the
// cull's share and per-stage times. The modes run one after the other, or take turns a few steps at a
// time (`interleave`), so that this shared machine's drift hits every mode alike and the ratios of one
// run mean something.
#pragma once
#include <nlohmann/json.hpp>
#include <string>

namespace gss::bench {

struct OffloadOptions {
  size_t gaussians = 1000000;
  int steps = 20, warmup = 5, stage_steps = 5;
  // Measured steps a mode takes per turn: 0 runs each mode's steps in one go, mode after mode (and holds
  // one trainer at a time); N > 0 holds every mode's trainer and lets them take N steps in turn.
  int interleave = 0;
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
};

// The whole report (scene, one entry per mode under "runs", machine); prints a line per mode.
nlohmann::json run_offload_bench(const std::string& device, const OffloadOptions& o);

}  // namespace gss::bench
