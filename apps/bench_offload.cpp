#include "bench_offload.h"

#include <stdlib.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <sstream>
#include <vector>

#include "app_common.h"
#include "bench_machine.h"
#include "bench_offload_scene.h"
#include "bench_stream.h"
#include "gsscale/errors.h"
#include "gsscale/ledger.h"
#include "render/stage_timer.h"
#include "train/host_appearance.h"
#include "train/host_threads.h"
#include "train/trainer.h"

namespace gss::bench {
namespace {

using Clock = std::chrono::steady_clock;

// CPU seconds of every thread of this process (the host's and the CPU device's worker threads alike).
double process_cpu_seconds() {
  timespec t{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return double(t.tv_sec) + 1e-9 * double(t.tv_nsec);
}

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const size_t h = v.size() / 2;
  return v.size() % 2 ? v[h] : 0.5 * (v[h - 1] + v[h]);
}

// "gsscale+h1+idle": the mode, then the row's thread schedule (host Adam team 1, SCHED_IDLE); "+unordered"
// keeps the points' order for the Gaussians' ids (TrainConfig::spatial_order false); "+nofwd" runs the host
// Adam in the step (TrainConfig::forwarding false) in any gsscale mode.
TrainConfig mode_config(const std::string& scene, const OffloadOptions& o, const std::string& mode_name) {
  const std::string mode = mode_name.substr(0, mode_name.find('+'));
  TrainConfig cfg;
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
      throw InputError("mode '" + mode_name + "': unknown suffix '+" + opt +
                       "' (+hN, +idle, +normal, +unordered, +nofwd)");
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
  cfg.offload = mode == "none"       ? TrainConfig::Offload::none
                : mode == "baseline" ? TrainConfig::Offload::baseline
                                     : TrainConfig::Offload::gsscale;
  // The scene's views see ~7% of the Gaussians, under the default 0.3: "gsscale-split" lowers the threshold
  // so every view is rendered in two parts (the cost of splitting); "gsscale-no-split" turns it off.
  if (mode == "gsscale-split") cfg.split_threshold = 0.05f;
  if (mode == "gsscale-no-split") cfg.split_threshold = 0.f;
  if (!o.device_budget.empty()) cfg.device_budget = parse_bytes(o.device_budget);
  if (mode == "gsscale-no-forwarding") cfg.forwarding = false;
  cfg.deferred = mode == "gsscale-no-deferred" ? DeferredMode::dense
                 : mode == "gsscale-approx"    ? DeferredMode::approx
                                               : DeferredMode::exact;
  return cfg;
}

// One schedule of the "gsscale-schedules" row and what its steps measured.
struct Schedule {
  std::string name;
  bool forwarding = true, idle = false;
  int host_threads = 0, serial_threads = 0;
  std::vector<double> ms;
  std::vector<uint32_t> visible;
  double host_s = 0, hidden_s = 0;
  int calls = 0;
};

std::vector<Schedule> parse_schedules(const std::string& list) {
  std::vector<Schedule> schedules;
  std::stringstream ss(list);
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
      else if (p.size() > 1 && (p[0] == 'h' || p[0] == 's') &&
               p.find_first_not_of("0123456789", 1) == std::string::npos)
        (p[0] == 'h' ? sc.host_threads : sc.serial_threads) = std::stoi(p.substr(1));
      else
        throw InputError("--schedules: unknown part '" + p + "' in '" + item + "'");
    }
    schedules.push_back(sc);
  }
  if (schedules.empty()) throw InputError("--schedules: none given");
  return schedules;
}

nlohmann::json thread_split_json(const HostThreadSplit& split) {
  return {{"cores", split.cores},
          {"device_threads", split.device_threads},
          {"host_adam_threads_overlapped", split.overlap},
          {"host_adam_threads_serial", split.serial},
          {"host_idle_priority", split.idle_priority}};
}

// "gsscale-brute-cull": gsscale with the brute-force cull (every Gaussian projected each step) instead of
// the spatial index; the trainer reads GSS_CULL_INDEX when it is built, so the variable is set around that.
class CullIndexOff {
 public:
  explicit CullIndexOff(bool off) : set_(off) {
    if (!set_) return;
    const char* v = std::getenv("GSS_CULL_INDEX");
    had_ = v != nullptr;
    if (v) before_ = v;
    setenv("GSS_CULL_INDEX", "0", 1);
  }
  ~CullIndexOff() {
    if (!set_) return;
    if (had_)
      setenv("GSS_CULL_INDEX", before_.c_str(), 1);
    else
      unsetenv("GSS_CULL_INDEX");
  }
  CullIndexOff(const CullIndexOff&) = delete;
  CullIndexOff& operator=(const CullIndexOff&) = delete;

 private:
  bool set_ = false, had_ = false;
  std::string before_;
};

// One mode's trainer and its row. Its measured steps come in turns (take_turn), so that several runs can
// share the machine's drift; each turn's host Adam bandwidth is paired with the triad measured after it.
class OffloadRun {
 public:
  OffloadRun(const std::string& device, const std::string& scene, const OffloadOptions& o, const std::string& mode_name)
      : o_(o), mode_(mode_name.substr(0, mode_name.find('+'))), ctx_(device) {
    TrainConfig cfg = mode_config(scene, o, mode_name);
    if (mode_ == "gsscale-schedules") schedules_ = parse_schedules(o.schedules);
    gsscale_row_ = mode_.rfind("gsscale", 0) == 0;
    row_["mode"] = mode_name;
    if (gsscale_row_) {
      const char* v = std::getenv("GSS_CULL_INDEX");
      row_["cull_index"] = mode_ != "gsscale-brute-cull" && !(v && std::string(v) == "0");
    }
    // gsscale-schedules: blocks of 3 steps per schedule, the first of each block not counted (a forwarding
    // step leaves its host Adam to the next step, so the step after a change runs the other schedule's).
    const int blocks = (o.steps + kPerBlock - 2) / (kPerBlock - 1);
    measured_steps_ = schedules_.empty() ? o.steps : blocks * kPerBlock * int(schedules_.size());

    const auto t_init = Clock::now();
    try {
      CullIndexOff cull_off(mode_ == "gsscale-brute-cull");
      trainer_ = std::make_unique<Trainer>(ctx_, cfg);
    } catch (const OutOfDeviceMemory& e) {  // the resident part alone does not fit the budget
      row_["error"] = e.what();
      std::printf("  %-22s FAILED: %s\n", mode_.c_str(), e.what());
      return;
    }
    trainer_->impl().set_host_adam_traffic(&traffic_);
    row_["init_s"] = std::chrono::duration<double>(Clock::now() - t_init).count();
    if (gsscale_row_) row_["thread_split"] = thread_split_json(trainer_->impl().host_thread_split());
    row_["num_gaussians"] = trainer_->gaussian_count();
    row_["peak_device_bytes_init"] = ctx_.ledger().peak(Residency::device);
    if (cfg.device_budget > 0) row_["device_budget_bytes"] = cfg.device_budget;
    forwarding_ = cfg.forwarding;
    host_threads_ = cfg.host_threads;
    host_idle_ = cfg.host_idle_priority;
  }

  OffloadRun(const OffloadRun&) = delete;
  OffloadRun& operator=(const OffloadRun&) = delete;

  ~OffloadRun() {
    trainer_.reset();  // before traffic_, which the trainer may still count into as it is destroyed
  }

  bool running() const { return !row_.contains("error") && done_ < measured_steps_; }

  void warm_up() {
    guard([&] {
      for (int i = 0; i < o_.warmup; ++i) trainer_->step();
      ctx_.ledger().reset_peaks();
      traffic_.clear();
    });
  }

  // Up to `steps` more measured steps.
  void take_turn(int steps) {
    if (!running()) return;
    const HostAdamTraffic turn_start = traffic_;
    guard([&] {
      for (int n = 0; n < steps && done_ < measured_steps_; ++n, ++done_) {
        Schedule* sc = schedules_.empty() ? nullptr : &schedules_[size_t(done_ / kPerBlock) % schedules_.size()];
        const HostAdamTraffic before = traffic_;
        if (sc) trainer_->impl().set_host_schedule(sc->forwarding, sc->host_threads, sc->idle, sc->serial_threads);
        const double cpu_start = process_cpu_seconds();
        const StepStats s = trainer_->step();
        cpu_ms_.push_back((process_cpu_seconds() - cpu_start) * 1e3);
        if (sc && done_ % kPerBlock > 0) {
          sc->ms.push_back(s.seconds * 1e3);
          sc->visible.push_back(s.visible);
          sc->calls += traffic_.calls - before.calls;
          sc->host_s += traffic_.seconds - before.seconds;
          sc->hidden_s += traffic_.hidden_seconds - before.hidden_seconds;
        }
        step_ms_.push_back(s.seconds * 1e3);
        visible_ += double(s.visible) / double(std::max<uint32_t>(s.gaussians, 1));
        parts_ += s.parts;
        (done_ == 0 ? loss_first_ : loss_last_) = s.loss;
      }
    });
    const double seconds = traffic_.seconds - turn_start.seconds;
    turn_adam_gbps_.push_back(seconds > 0 ? double(traffic_.bytes - turn_start.bytes) / seconds * 1e-9 : 0.0);
  }

  // The STREAM triad measured after the turns of a round: paired with this run's last turn.
  void triad_after_turn(double gbps) {
    if (triads_.size() < turn_adam_gbps_.size()) triads_.push_back(gbps);
  }

  nlohmann::json finish() {
    if (!row_.contains("error")) guard([&] { summarize(); });
    print();
    return row_;
  }

 private:
  static constexpr int kPerBlock = 3;

  // A run the device budget refuses keeps its row, with the error, and takes no more turns.
  template <class F>
  void guard(F&& body) {
    if (row_.contains("error")) return;
    try {
      body();
    } catch (const OutOfDeviceMemory& e) {
      row_["error"] = e.what();
      row_["peak_device_bytes"] = ctx_.ledger().peak(Residency::device);
    }
  }

  void summarize() {
    const HostAdamTraffic measured = traffic_;
    if (!schedules_.empty()) summarize_schedules();
    row_["peak_device_bytes"] = ctx_.ledger().peak(Residency::device);
    // With the idle buffers the context's pool keeps for reuse (peak_device_bytes: those in use only).
    row_["peak_device_reserved_bytes"] = ctx_.ledger().peak_reserved(Residency::device);
    row_["peak_mapped_host_bytes"] = ctx_.ledger().peak(Residency::mapped_host);
    nlohmann::json holders = nlohmann::json::array();
    for (const auto& h : ctx_.ledger().peak_holders(Residency::device)) {
      if (holders.size() >= 8) break;
      holders.push_back({{"owner", h.owner}, {"bytes", h.bytes}});
    }
    row_["peak_device_holders"] = holders;
    const int steps = int(step_ms_.size());
    row_["ms_per_step"] = median(step_ms_);
    row_["ms_per_step_all"] = step_ms_;
    // How busy the cores were during the measured steps: the process's CPU time over wall time x cores.
    // A step near 1 has no idle core left for overlap to fill (forwarding can only hide what is idle).
    row_["cpu_ms_per_step"] = median(cpu_ms_);
    std::vector<double> busy;
    const double cores = available_cores();
    for (size_t i = 0; i < step_ms_.size(); ++i)
      if (step_ms_[i] > 0) busy.push_back(cpu_ms_[i] / (step_ms_[i] * cores));
    row_["cpu_busy"] = median(busy);
    row_["visible_fraction"] = visible_ / std::max(steps, 1);
    row_["parts_per_step"] = parts_ / std::max(steps, 1);
    row_["loss_first"] = loss_first_;
    row_["loss_last"] = loss_last_;
    row_["triad_gbps"] = median(triads_);
    row_["triad_gbps_all"] = triads_;
    if (measured.calls > 0) {
      row_["host_adam_gbps"] = double(measured.bytes) / measured.seconds * 1e-9;
      // Each turn's bandwidth over the triad right after it, the median over the turns.
      std::vector<double> ratios;
      for (size_t i = 0; i < triads_.size(); ++i)
        if (turn_adam_gbps_[i] > 0 && triads_[i] > 0) ratios.push_back(turn_adam_gbps_[i] / triads_[i]);
      row_["host_adam_vs_triad"] = median(ratios);
      row_["host_adam_ms_per_step"] = measured.seconds * 1e3 / measured.calls;
      row_["host_adam_ms"] = measured.seconds * 1e3 / measured.calls;
      // The share of the host Adam that ran while the step's main thread drove the device (forwarding).
      row_["overlap_fraction"] = measured.seconds > 0 ? measured.hidden_seconds / measured.seconds : 0.0;
      row_["host_adam_bytes_per_step"] = measured.bytes / uint64_t(measured.calls);
      row_["host_adam_rows_per_step"] = {{"touched", measured.touched_rows / uint64_t(measured.calls)},
                                         {"forced", measured.forced_rows / uint64_t(measured.calls)},
                                         {"ahead", measured.ahead_rows / uint64_t(measured.calls)},
                                         {"moved", measured.moved_rows / uint64_t(measured.calls)}};
      row_["host_adam_row_moves_per_step"] = measured.row_moves / uint64_t(measured.calls);
    } else {
      row_["host_adam_gbps"] = nullptr;  // no host Adam in this mode
    }
    stage_timed_steps();
  }

  void summarize_schedules() {
    nlohmann::json list = nlohmann::json::array();
    std::printf("  %s, step by step in turn:\n", mode_.c_str());
    for (const Schedule& sc : schedules_) {
      trainer_->impl().set_host_schedule(sc.forwarding, sc.host_threads, sc.idle, sc.serial_threads);
      const HostThreadSplit split = trainer_->impl().host_thread_split();
      const double host_ms = sc.calls > 0 ? sc.host_s * 1e3 / sc.calls : 0.0;
      const double overlap = sc.host_s > 0 ? sc.hidden_s / sc.host_s : 0.0;
      list.push_back({{"schedule", sc.name},
                      {"forwarding", sc.forwarding},
                      {"thread_split", thread_split_json(split)},
                      {"ms_per_step", median(sc.ms)},
                      {"ms_per_step_all", sc.ms},
                      {"visible_all", sc.visible},
                      {"host_adam_ms", host_ms},
                      {"overlap_fraction", overlap}});
      std::printf(
          "    %-16s %8.1f ms/step  host Adam %.1f ms (%.0f%% hidden)  [device %d + host Adam %d%s / %d in the "
          "step, of %d cores]\n",
          sc.name.c_str(), median(sc.ms), host_ms, 100 * overlap, split.device_threads, split.overlap,
          split.idle_priority ? " idle" : "", split.serial, split.cores);
    }
    row_["schedules"] = list;
    trainer_->impl().set_host_schedule(forwarding_, host_threads_, host_idle_, 0);
  }

  // Per-stage times in separate steps: every stage waits for the device, so these steps are slower.
  void stage_timed_steps() {
    StageTimer timer;
    std::map<std::string, std::vector<double>> stage_ms;
    std::vector<double> timed_ms;
    traffic_.clear();
    for (int i = 0; i < o_.stage_steps; ++i) {
      timer.clear();
      trainer_->impl().set_stage_timer(&timer);
      const StepStats s = trainer_->step();
      trainer_->impl().set_stage_timer(nullptr);
      timed_ms.push_back(s.seconds * 1e3);
      for (const auto& [name, ms] : timer.ms()) stage_ms[name].push_back(ms);
    }
    nlohmann::json stages = nlohmann::json::object();
    for (const char* name : {"cull", "gather", "render", "loss", "backward", "adam", "host"}) stages[name] = 0.0;
    for (const auto& [name, v] : stage_ms) stages[name] = median(v);
    if (traffic_.calls > 0) stages["host_adam"] = traffic_.seconds * 1e3 / traffic_.calls;
    row_["stages"] = stages;
    row_["ms_per_step_stage_timed"] = median(timed_ms);
    if (gsscale_row_) {
      // The view's cull (stage "cull") and the index's refit after the geometry Adam ("cull_refit", 0 with
      // the brute force), from the stage-timed steps; shares of those steps' median.
      const double step = row_["ms_per_step_stage_timed"].get<double>();
      const double cull = stages["cull"].get<double>();
      const double refit = stages.contains("cull_refit") ? stages["cull_refit"].get<double>() : 0.0;
      row_["cull_ms"] = cull;
      row_["cull_refit_ms"] = refit;
      row_["cull_share"] = step > 0 ? cull / step : 0.0;
      row_["cull_and_refit_share"] = step > 0 ? (cull + refit) / step : 0.0;
    }
  }

  void print() const {
    const std::string name = row_["mode"].get<std::string>();
    std::printf("  %-22s", name.c_str());
    if (row_.contains("thread_split"))
      std::printf(" [device %d + host Adam %d%s of %d cores]", row_["thread_split"]["device_threads"].get<int>(),
                  row_["thread_split"]["host_adam_threads_overlapped"].get<int>(),
                  row_["thread_split"]["host_idle_priority"].get<bool>() ? " idle" : "",
                  row_["thread_split"]["cores"].get<int>());
    if (row_.contains("error")) {
      std::printf(" FAILED: %s\n", row_["error"].get<std::string>().c_str());
    } else {
      std::printf(" %8.1f ms/step (cores %.0f%% busy)  peak device %s (%s with the pool's idle buffers)  visible %.3f",
                  row_["ms_per_step"].get<double>(), 100.0 * row_["cpu_busy"].get<double>(),
                  format_bytes(row_["peak_device_bytes"].get<uint64_t>()).c_str(),
                  format_bytes(row_["peak_device_reserved_bytes"].get<uint64_t>()).c_str(),
                  row_["visible_fraction"].get<double>());
      if (!row_["host_adam_gbps"].is_null())
        std::printf("  host Adam %.2f GB/s = %.2f x triad (%.1f ms, %.0f%% hidden)",
                    row_["host_adam_gbps"].get<double>(), row_["host_adam_vs_triad"].get<double>(),
                    row_["host_adam_ms_per_step"].get<double>(), 100.0 * row_["overlap_fraction"].get<double>());
      if (row_.contains("cull_ms"))
        std::printf("  cull %.1f ms + refit %.1f ms (%.1f%% of the step)", row_["cull_ms"].get<double>(),
                    row_["cull_refit_ms"].get<double>(), 100.0 * row_["cull_and_refit_share"].get<double>());
      std::printf("  triad %.2f GB/s\n", row_["triad_gbps"].get<double>());
      std::printf("    stages:");
      for (const auto& [stage, ms] : row_["stages"].items()) std::printf(" %s %.1f", stage.c_str(), ms.get<double>());
      std::printf("\n");
    }
    std::fflush(stdout);
  }

  const OffloadOptions& o_;
  std::string mode_;
  bool gsscale_row_ = false;
  std::vector<Schedule> schedules_;
  bool forwarding_ = true, host_idle_ = false;
  int host_threads_ = 0;
  int measured_steps_ = 0, done_ = 0;
  nlohmann::json row_;
  Context ctx_;
  HostAdamTraffic traffic_;
  std::unique_ptr<Trainer> trainer_;
  std::vector<double> step_ms_, cpu_ms_, turn_adam_gbps_, triads_;
  double visible_ = 0, parts_ = 0, loss_first_ = 0, loss_last_ = 0;
};

// The runs take their turns round after round, a triad after each round (one mode alone: its steps in
// one turn, then the triad).
std::vector<nlohmann::json> run_modes(const std::string& device, const std::string& scene, const OffloadOptions& o,
                                      const std::vector<std::string>& modes, int turn) {
  std::vector<std::unique_ptr<OffloadRun>> runs;
  for (const std::string& m : modes) {
    runs.push_back(std::make_unique<OffloadRun>(device, scene, o, m));
    runs.back()->warm_up();
  }
  const auto any_running = [&] {
    return std::any_of(runs.begin(), runs.end(), [](const auto& r) { return r->running(); });
  };
  while (any_running()) {
    for (auto& r : runs) r->take_turn(turn);
    const double triad = triad_gbps();
    for (auto& r : runs) r->triad_after_turn(triad);
  }
  std::vector<nlohmann::json> rows;
  for (auto& r : runs) rows.push_back(r->finish());
  return rows;
}

}  // namespace

nlohmann::json run_offload_bench(const std::string& device, const OffloadOptions& o) {
  namespace fs = std::filesystem;
  // As gsscale-train does for the offload modes: one generic PoCL build per kernel instead of one per
  // launch size (set before the first OpenCL call; every row runs with the same setting).
  setenv("POCL_WORK_GROUP_SPECIALIZATION", "0", 0);
  app::set_cpu_device_threads(o.device_threads);
  if (o.steps < 1 || o.warmup < 0 || o.stage_steps < 0 || o.interleave < 0)
    throw InputError("bad --steps/--warmup/--stage-steps/--interleave");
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
      if (std::find(known.begin(), known.end(), m.substr(0, m.find('+'))) == known.end())
        throw InputError("unknown mode '" + m + "'");
      mode_config("", o, m);  // a bad suffix fails here, before any run
      modes.push_back(m);
    }
  }
  std::string scene = o.scene_dir;
  bool remove = false;
  if (scene.empty()) {
    std::string tmpl = (fs::temp_directory_path() / "gss-offload-XXXXXX").string();
    if (!mkdtemp(tmpl.data())) throw Error("cannot create a temp folder for the scene");
    scene = tmpl;
    remove = !o.keep_scene;
  }
  nlohmann::json j;
  if (!fs::exists(fs::path(scene) / "sparse" / "0")) {
    CitySceneOptions so;
    so.points = o.gaussians;
    so.width = o.width, so.height = o.height;
    so.grid = o.grid;
    so.extent = o.extent;
    so.altitude = o.altitude;
    so.tilt_deg = o.tilt;
    const CitySceneInfo info = write_city_scene(scene, so);
    std::printf(
        "scene: %zu points, %d views %dx%d, written in %.1f s to %s; points projecting into a view: "
        "%.3f (min %.3f, max %.3f)\n",
        info.points, info.views, o.width, o.height, info.seconds, scene.c_str(), info.mean_projected_fraction,
        info.min_projected_fraction, info.max_projected_fraction);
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
  if (o.prime && std::any_of(modes.begin(), modes.end(), [](const std::string& m) { return m != "none"; })) {
    // PoCL specializes each kernel on its launch size; in gsscale the visible count changes every view, so
    // a first run builds kernels in most steps. The same views come back in the same order in every run,
    // so one untimed pass primes PoCL's kernel cache for all the gsscale rows.
    std::printf("priming pass (gsscale, cold PoCL kernel cache for the visible-subset sizes):\n");
    nlohmann::json prime = run_modes(device, scene, o, {"gsscale"}, o.steps).front();
    prime["mode"] = "gsscale (priming pass)";
    j["prime"] = prime;
    // The parts of split views are other launch sizes again.
    if (std::find(modes.begin(), modes.end(), "gsscale-split") != modes.end()) {
      nlohmann::json prime_split = run_modes(device, scene, o, {"gsscale-split"}, o.steps).front();
      prime_split["mode"] = "gsscale-split (priming pass)";
      j["prime_split"] = prime_split;
    }
  }
  nlohmann::json runs = nlohmann::json::array();
  if (o.interleave > 0) {
    std::printf("modes in turn, %d measured steps each per turn:\n", o.interleave);
    for (nlohmann::json& row : run_modes(device, scene, o, modes, o.interleave)) runs.push_back(std::move(row));
  } else {
    for (const std::string& m : modes) runs.push_back(run_modes(device, scene, o, {m}, 1 << 30).front());
  }
  std::string label;
  {
    Context ctx(device);
    label = ctx.device().label;
  }
  j["runs"] = runs;
  j["steps"] = {
      {"warmup", o.warmup}, {"measured", o.steps}, {"stage_timed", o.stage_steps}, {"interleave", o.interleave}};
  j["sh_degree"] = o.sh_degree;
  j["machine"] = machine_json();
  j["machine"]["device"] = label;
  j["machine"]["loadavg_before"] = load_before;
  j["host_adam_bytes"] =
      "per tensor (opacity w=1, SH w=3K): moved rows * w * 4 B * 3 arrays * 2 (read+write) + (touched - ahead) rows "
      "* w * 4 (gradients); once for both: touched * 4 (ids) + rows * 2 (their shared skip counters); moved = "
      "touched - ahead + forced (deferred; ahead: moved in place by exact mode's forwarding) or all rows (dense); "
      "seconds inside HostAdam::step only; overlap_fraction = the part of "
      "those seconds before the step waited for the host Adam thread / seconds; host_adam_vs_triad = each "
      "turn's bandwidth over the triad measured right after that turn, the median over the turns";
  if (remove) fs::remove_all(scene);
  return j;
}

}  // namespace gss::bench
