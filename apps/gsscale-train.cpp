// gsscale-train: trains a COLMAP, Blender or nerfstudio capture to a 3DGS model (Inria-layout PLY) on an
// OpenCL device.
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdlib>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>

#include <gsscale/context.h>
#include <gsscale/errors.h>
#include <gsscale/evaluate.h>
#include <gsscale/ply.h>
#include <gsscale/trainer.h>

#include "app_common.h"
#include "mpi_world.h"
#include "train_cells.h"

namespace fs = std::filesystem;

namespace {

// "step N: G Gaussians, test PSNR ..." (or that there are no test views to measure).
std::string eval_summary(const gss::EvalResult& r) {
  char line[400], lpips[40] = "";
  if (!std::isnan(r.lpips)) std::snprintf(lpips, sizeof lpips, ", LPIPS %.4f", r.lpips);
  if (r.views.empty()) {
    std::snprintf(line, sizeof line, "step %d: %u Gaussians, no test views (--test-every 0)", r.step, r.gaussians);
    return line;
  }
  const gss::ViewMetrics& worst = *std::min_element(
      r.views.begin(), r.views.end(), [](const gss::ViewMetrics& a, const gss::ViewMetrics& b) { return a.psnr < b.psnr; });
  std::snprintf(line, sizeof line, "step %d: %u Gaussians, test PSNR %.3f dB, SSIM %.4f%s over %zu views (worst %s: %.3f dB)",
                r.step, r.gaussians, r.psnr, r.ssim, lpips, r.views.size(), worst.name.c_str(), worst.psnr);
  return line;
}

// Why an evaluation has no LPIPS, on stderr, once per run (not when --no-lpips asked for that).
void note_lpips(const gss::EvalResult& r, bool wanted) {
  static bool noted = false;
  if (noted || !wanted || r.views.empty() || !std::isnan(r.lpips)) return;
  noted = true;
  std::fprintf(stderr, "gsscale-train: no LPIPS in metrics.json: %s\n", r.lpips_note.c_str());
}

std::atomic<bool> g_stop{false};
extern "C" void request_stop(int) { g_stop = true; }

// One status line: a bar when stderr is a terminal (redrawn in place), otherwise a line every 5%.
class Progress {
 public:
  explicit Progress(int total, std::string label = "")
      : total_(total), tty_(isatty(fileno(stderr))), label_(label.empty() ? label : label + ": ") {}
  void update(const gss::StepStats& s, double it_per_s) {
    const int pct = total_ > 0 ? int(100.0 * s.step / total_) : 100;
    if (!tty_ && pct < next_pct_ && s.step != total_) return;
    next_pct_ = pct + 5;
    const int width = 30, filled = total_ > 0 ? int(double(width) * s.step / total_) : width;
    const double eta = it_per_s > 0 ? (total_ - s.step) / it_per_s : 0;
    std::fprintf(stderr, "%s%s[%-*s] %d/%d  loss %.4f  PSNR %.2f  %u Gaussians  %.0f MB  %.1f it/s  ETA %d:%02d%s",
                 tty_ ? "\r" : "", label_.c_str(), width, std::string(filled, '=').c_str(), s.step, total_, s.loss, s.psnr,
                 s.gaussians, double(s.device_bytes) / (1 << 20), it_per_s, int(eta) / 60, int(eta) % 60,
                 tty_ ? "" : "\n");
    std::fflush(stderr);
  }
  void done() {
    if (tty_) std::fprintf(stderr, "\n");
  }

 private:
  int total_;
  bool tty_;
  std::string label_;  // "cell 3 of 4: " in a partitioned run
  int next_pct_ = 0;
};

// Runs the trainer to the end with a progress line; Ctrl-C / SIGTERM (g_stop) checkpoints and returns
// interrupted. `on_eval` reports the final evaluation (none for a cell: it has no test views).
gss::TrainOutcome run_trainer(gss::Trainer& trainer, const std::string& label,
                              const std::function<void(const gss::EvalResult&)>& on_eval) {
  Progress progress(trainer.config().iterations, label);
  const auto start = std::chrono::steady_clock::now();
  const int first = trainer.step_count();
  gss::TrainCallbacks callbacks;
  callbacks.stop = &g_stop;
  callbacks.on_step = [&](const gss::StepStats& s) {
    const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    progress.update(s, (s.step - first) / std::max(elapsed, 1e-9));
  };
  callbacks.on_eval = [&](const gss::EvalResult& r) {
    progress.done();
    if (on_eval) on_eval(r);
  };
  const gss::TrainOutcome outcome = trainer.train(callbacks);
  if (outcome == gss::TrainOutcome::interrupted) progress.done();
  return outcome;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Train a 3D Gaussian Splatting model from a COLMAP, Blender or nerfstudio capture", "gsscale-train");
  gss::TrainConfig cfg;
  std::string device, offload = "none";
  bool resume = false, eval_only = false, white_background = false;
  size_t cache_mb = cfg.image_cache_bytes >> 20;
  app.add_option("--data", cfg.data_dir,
                 "capture folder: COLMAP (sparse/0 or sparse, images/), Blender (transforms_train.json and "
                 "transforms_test.json) or nerfstudio (transforms.json)")
      ->required();
  app.add_option("--out", cfg.out_dir, "output folder: point_cloud.ply, ply/, checkpoint/, metrics.json")->required();
  app.add_option("--images", cfg.images_dir, "COLMAP: image folder (default DATA/images)");
  app.add_option("--iterations", cfg.iterations, "training steps")->capture_default_str();
  app.add_option("--test-every", cfg.test_every,
                 "hold out every N-th image by sorted name (0: none); Blender captures and nerfstudio ones with "
                 "train_filenames bring their own split")
      ->capture_default_str();
  app.add_option("--downscale", cfg.downscale,
                 "image downscale factor (uses DATA/images_N, or FOLDER_N beside a transforms file's image folder, "
                 "when present)")
      ->check(CLI::PositiveNumber)->capture_default_str();
  app.add_flag("--undistort", cfg.undistort,
               "undistort COLMAP SIMPLE_RADIAL, RADIAL and OPENCV cameras and nerfstudio k1..p2 on load "
               "(default: refuse them)");
  app.add_option("--sh-degree", cfg.sh_degree, "spherical harmonics degree")->check(CLI::Range(0, 3))
      ->capture_default_str();
  app.add_option("--sh-degree-interval", cfg.sh_degree_interval,
                 "steps per SH degree increase (default: 1000, scaled like the refine steps)");
  app.add_option("--ssim-lambda", cfg.ssim_lambda, "weight of 1 - SSIM in the loss")->capture_default_str();
  app.add_option("--seed", cfg.seed, "seed of the view order, random backgrounds and splits")->capture_default_str();
  app.add_option("--save-every", cfg.save_every, "also write ply/step_N.ply and a checkpoint every N steps")
      ->capture_default_str();
  app.add_flag("--resume", resume, "continue from OUT/checkpoint when it exists");
  app.add_flag("--eval-only", eval_only, "evaluate OUT/checkpoint on the test views and write metrics.json");
  std::string eval_ply;
  app.add_option("--eval-ply", eval_ply,
                 "score this 3DGS PLY (Inria layout, from any trainer) on the test views of --data instead of "
                 "training, and write OUT/metrics.json")
      ->check(CLI::ExistingFile)
      ->excludes("--eval-only")
      ->excludes("--resume");
  app.add_option("--num-downscales", cfg.num_downscales,
                 "coarse to fine: train the first --resolution-schedule steps on images reduced by 2^N, then by "
                 "half that, ... down to full size (nerfstudio's splatfacto; 0: full size throughout)")
      ->check(CLI::Range(0, 6))
      ->capture_default_str();
  app.add_option("--resolution-schedule", cfg.resolution_schedule, "coarse to fine: steps per resolution level")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_flag("--random-background", cfg.random_background,
               "train over a random background colour every step (images with alpha are composited over it too; "
               "the evaluation stays over --background)");
  app.add_flag("--save-eval-images", cfg.save_eval_images,
               "write OUT/eval/<view>.png for every test view: ground truth | render | error x4");
  app.add_flag("--white-background", white_background,
               "composite over white instead of black (the default for Blender captures)");
  bool no_lpips = false;
  app.add_flag("--no-lpips", no_lpips, "evaluate PSNR and SSIM only (LPIPS costs about 0.3 s per 800x800 view)");
  app.add_option("--lpips-weights", cfg.lpips_weights,
                 "LPIPS weights file (default: $GSS_LPIPS_WEIGHTS, else ~/.cache/gsscale/lpips/alex-v0.1.bin, "
                 "which scripts/setup.sh writes)")
      ->check(CLI::ExistingFile);
  std::vector<float> background;
  app.add_option("--background", background, "background colour R,G,B in 0..1 (default 0,0,0; Blender: 1,1,1)")
      ->delimiter(',')
      ->expected(3);
  app.add_option("--offload", offload,
                 "where the model lives: none (all on the device), baseline (all in host memory: host culling and "
                 "dense host Adam) or gsscale (geometry on the device, appearance and its Adam in host memory, only "
                 "the visible Gaussians per step)")
      ->check(CLI::IsMember({"none", "baseline", "gsscale"}))
      ->capture_default_str();
  bool no_forwarding = false, no_deferred = false;
  std::string deferred = "exact";
  app.add_flag("--no-forwarding", no_forwarding,
               "gsscale: run the host Adam in the step, after the device work, instead of overlapping it");
  app.add_flag("--no-deferred", no_deferred, "gsscale: dense host Adam (every row every step)");
  app.add_option("--deferred", deferred, "gsscale: deferred update restoration, exact (replays skipped moves) or "
                                         "approx (the paper's closed form, ignores eps)")
      ->check(CLI::IsMember({"exact", "approx"}))
      ->capture_default_str();
  int device_threads = 0;
  app.add_option("--host-threads", cfg.host_threads,
                 "gsscale: OpenMP threads of the host Adam while it overlaps the device (0 = the cores a CPU "
                 "device's threads leave free, at least 1; every core on a GPU)")
      ->capture_default_str();
  app.add_flag("--host-idle-priority", cfg.host_idle_priority,
               "gsscale: the overlapped host Adam at the lowest CPU priority (SCHED_IDLE), back to normal when the "
               "step waits for it");
  app.add_option("--device-threads", device_threads,
                 "CPU device (PoCL): worker threads (sets POCL_MAX_PTHREAD_COUNT; 0 = PoCL's default, every core)")
      ->capture_default_str();
  std::string host_precision = "fp32";
  app.add_option("--host-precision", host_precision,
                 "gsscale: storage of the host Adam moments of opacity and SH, fp32, fp16 (m and sqrt(v) scaled by "
                 "2^22) or bf16; 16-bit halves their host bytes, the arithmetic stays fp32")
      ->check(CLI::IsMember({"fp32", "fp16", "bf16"}))
      ->capture_default_str();
  app.add_option("--split-threshold", cfg.split_threshold,
                 "gsscale: render a view in two balanced parts when it sees more than this fraction of the "
                 "Gaussians (0: only when the device budget requires it)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  std::string device_budget;
  app.add_option("--device-budget", device_budget,
                 "device memory the run may hold, e.g. 2G or 512M (gsscale: views are split further to fit; "
                 "default: no limit)");
  app.add_option("--timeline", cfg.timeline_path,
                 "write FILE.json: start and end of every device command, transfer and host stage per step, on "
                 "lanes (device compute, transfer, host, host optimizer); scripts/plot-timeline draws it");
  app.add_option("--timeline-steps", cfg.timeline_steps, "steps the timeline records, from the first")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_option("--cache-mb", cache_mb, "memory cap of the decoded image cache in MiB")->capture_default_str();
  app.add_option("--means-lr", cfg.means_lr, "means learning rate (times the scene scale)")->capture_default_str();
  app.add_option("--scales-lr", cfg.scales_lr, "log-scales learning rate")->capture_default_str();
  app.add_option("--quats-lr", cfg.quats_lr, "quaternions learning rate")->capture_default_str();
  app.add_option("--opacities-lr", cfg.opacities_lr, "opacity logits learning rate")->capture_default_str();
  app.add_option("--sh0-lr", cfg.sh0_lr, "SH DC learning rate")->capture_default_str();
  app.add_option("--shN-lr", cfg.shN_lr, "higher SH bands learning rate")->capture_default_str();
  app.add_option("--init-opa", cfg.init_opacity, "initial opacity of the SfM (or random) points")->capture_default_str();
  app.add_option("--init-points", cfg.random_init_points,
                 "random initialisation: this many Gaussians, uniform in a cube about the point the cameras look "
                 "at (used when the capture has no points, e.g. Blender, or with --random-init)")
      ->capture_default_str();
  app.add_option("--init-extent", cfg.random_init_extent,
                 "random initialisation: the cube's half-size as a fraction of the cameras' median distance to "
                 "that point (1/3: Inria's cube for NeRF-synthetic)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  app.add_flag("--random-init", cfg.random_init, "start from random points even when the capture has SfM points");
  app.add_flag("!--no-spatial-order", cfg.spatial_order,
               "keep the points' order for the initial Gaussians' ids (default: Morton order of the means, so a "
               "view's Gaussians are runs of nearby ids)");
  // The schedule's defaults depend on --iterations (gss::recipe_schedule), so the help states them.
  app.add_option("--refine-start-iter", cfg.densify.refine_start,
                 "first densification step (default: the recipe's 500, times --iterations / 30000 below 30000)");
  app.add_option("--refine-stop-iter", cfg.densify.refine_stop, "densification stops here (default: 15000, scaled)");
  app.add_option("--refine-every", cfg.densify.refine_every,
                 "steps between densifications (default: 100, less when that leaves under 10 in the window)");
  app.add_option("--reset-every", cfg.densify.reset_every,
                 "steps between opacity resets; the too-big prune starts after the first (default: 3000, scaled)");
  app.add_option("--grow-grad2d", cfg.densify.grow_grad2d, "mean 2D gradient that grows a Gaussian")
      ->capture_default_str();
  app.add_option("--grow-scale3d", cfg.densify.grow_scale3d, "clone below, split above (times scene scale)")
      ->capture_default_str();
  app.add_option("--prune-opa", cfg.densify.prune_opacity, "opacity below which Gaussians are pruned")
      ->capture_default_str();
  app.add_option("--prune-scale3d", cfg.densify.prune_scale3d, "scale above which Gaussians are pruned")
      ->capture_default_str();
  app.add_option("--prune-scale2d", cfg.densify.prune_scale2d,
                 "screen radius (times the larger image side) above which Gaussians are pruned, while "
                 "--refine-scale2d-stop-iter lasts")
      ->capture_default_str();
  app.add_option("--grow-scale2d", cfg.densify.grow_scale2d,
                 "a grow candidate wider on screen than this (times the larger image side) splits instead of "
                 "cloning, while --refine-scale2d-stop-iter lasts")
      ->capture_default_str();
  app.add_option("--refine-scale2d-stop-iter", cfg.densify.refine_scale2d_stop,
                 "the screen-size rules apply until this step (the prune after the first opacity reset; 0: never)")
      ->capture_default_str();
  app.add_option("--pause-refine-after-reset", cfg.densify.pause_after_reset,
                 "no densification in this many steps after each opacity reset")
      ->capture_default_str();
  app.add_flag("--late-prune", cfg.densify.late_prune,
               "after --refine-stop-iter, keep running the prune rules every --refine-every steps to the end of the "
               "run, without growth or resets (gsplat stops pruning there too)");
  app.add_option("--max-gaussians", cfg.densify.max_gaussians,
                 "densification never grows the model past this many Gaussians: beyond it, only the candidates "
                 "with the largest mean 2D gradient grow (0: no cap)")
      ->capture_default_str();
  int partition = 0;
  gss::PartitionOptions partition_options;
  app.add_option("--partition", partition,
                 "scale-out: cut the scene into N cells on the ground plane and train each on its own views and "
                 "points under OUT/cells/<c>/ (--iterations steps each; under mpirun -np K, rank r trains cells r, "
                 "r+K, ...), then merge their core Gaussians into OUT/point_cloud.ply (docs/scale-out.md)")
      ->check(CLI::PositiveNumber)
      ->excludes("--eval-only")
      ->excludes("--eval-ply");
  app.add_option("--partition-margin", partition_options.margin,
                 "scale-out: a cell's margin, as a fraction of its core's extent per side (the margin's points "
                 "and views train with the cell; only the core's Gaussians are kept)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  app.add_option("--partition-visibility", partition_options.visibility,
                 "scale-out: a view trains a cell when at least this share of the points it sees lie in the "
                 "cell's core and margin (or its camera is in the core)")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  gss::app::add_device_option(app, device);

  int exit_code = 0;
  std::unique_ptr<gss::app::MpiWorld> world;
  const int rc = gss::app::run(app, argc, argv, [&] {
    world = std::make_unique<gss::app::MpiWorld>(&argc, &argv);
    if (world->size() > 1 && partition == 0) {
      if (world->rank() != 0) {  // rank 0 says why
        exit_code = 2;
        return;
      }
      throw gss::InputError("started as " + std::to_string(world->size()) + " MPI ranks without --partition: every "
                            "rank would train the same model into " + cfg.out_dir + " (give --partition N)");
    }
    cfg.offload = offload == "gsscale"    ? gss::TrainConfig::Offload::gsscale
                  : offload == "baseline" ? gss::TrainConfig::Offload::baseline
                                          : gss::TrainConfig::Offload::none;
    cfg.forwarding = !no_forwarding;
    cfg.eval_lpips = !no_lpips;
    cfg.deferred = no_deferred ? gss::DeferredMode::dense
                               : (deferred == "approx" ? gss::DeferredMode::approx : gss::DeferredMode::exact);
    cfg.host_precision = host_precision == "fp16"   ? gss::HostPrecision::fp16
                         : host_precision == "bf16" ? gss::HostPrecision::bf16
                                                    : gss::HostPrecision::fp32;
    if (cfg.host_precision != gss::HostPrecision::fp32 && cfg.offload != gss::TrainConfig::Offload::gsscale)
      throw gss::InputError("--host-precision " + host_precision + " needs --offload gsscale (the host Adam)");
    // The recipe's schedule fitted to --iterations; a schedule flag given on the command line wins.
    gss::Schedule schedule = gss::recipe_schedule(cfg.iterations);
    const gss::Schedule given = gss::schedule_of(cfg);
    const auto keep = [&](const char* flag, int& field, int value) {
      if (app.count(flag) > 0) field = value;
    };
    keep("--refine-start-iter", schedule.refine_start, given.refine_start);
    keep("--refine-stop-iter", schedule.refine_stop, given.refine_stop);
    keep("--refine-every", schedule.refine_every, given.refine_every);
    keep("--reset-every", schedule.reset_every, given.reset_every);
    keep("--sh-degree-interval", schedule.sh_degree_interval, given.sh_degree_interval);
    gss::set_schedule(cfg, schedule);
    // Blender scenes are rendered over white by convention (and evaluated so): that is their default.
    // (--random-background changes the training backgrounds only; the evaluation's stays this one.)
    const bool background_given = app.count("--background") + app.count("--white-background") > 0;
    if (!background_given && gss::detect_capture_format(cfg.data_dir) == gss::CaptureFormat::blender) {
      white_background = true;
      std::fprintf(stderr, "gsscale-train: Blender capture: white background%s (its convention; --background R,G,B "
                           "to change)\n", cfg.random_background ? " for the evaluation" : "");
    }
    if (white_background) cfg.background = {1.f, 1.f, 1.f};
    if (!background.empty()) cfg.background = {background[0], background[1], background[2]};
    cfg.image_cache_bytes = cache_mb << 20;
    if (!device_budget.empty()) cfg.device_budget = gss::parse_bytes(device_budget);
    // A file size limit (ulimit -f) must fail the write with EFBIG and its error message, not kill us.
    std::signal(SIGXFSZ, SIG_IGN);
    // PoCL specializes every kernel on its launch size; the offload modes launch new sizes nearly every
    // step (the visible count changes with the view), so by default they would build kernels most steps
    // (0.2 against 15 it/s cold, docs/accuracy.md). One generic build per kernel, unless the user chose.
    if (cfg.offload != gss::TrainConfig::Offload::none) setenv("POCL_WORK_GROUP_SPECIALIZATION", "0", 0);
    gss::app::set_cpu_device_threads(device_threads);  // before the first OpenCL call
    gss::Context ctx(device);
    if (!eval_ply.empty()) {  // another model on this capture's split: no training, no checkpoint
      const gss::Dataset data = gss::Dataset::open(cfg.data_dir, gss::dataset_options(cfg));
      gss::EvalOptions options;
      options.background = cfg.background;
      options.sh_degree = cfg.sh_degree;
      if (cfg.save_eval_images) options.comparison_dir = (fs::path(cfg.out_dir) / "eval").string();
      options.lpips = cfg.eval_lpips;
      options.lpips_weights = cfg.lpips_weights;
      const gss::EvalResult r = gss::evaluate_model(ctx, data, gss::read_ply(eval_ply), options);
      note_lpips(r, cfg.eval_lpips);
      fs::create_directories(cfg.out_dir);
      gss::write_metrics((fs::path(cfg.out_dir) / "metrics.json").string(), ctx, r, 0.0);
      std::printf("%s: %s\n", eval_ply.c_str(), eval_summary(r).c_str());
      return;
    }
    if (partition > 0) {
      partition_options.cells = partition;
      std::signal(SIGINT, request_stop);
      std::signal(SIGTERM, request_stop);
      gss::app::CellRunOptions run;
      run.partition = partition_options;
      run.resume = resume;
      run.train = [](gss::Trainer& trainer, const std::string& label) { return run_trainer(trainer, label, {}); };
      run.on_merged = [&](const gss::EvalResult& r) {
        note_lpips(r, cfg.eval_lpips);
        std::printf("merged %d cells: %s; wrote %s\n", partition, eval_summary(r).c_str(), cfg.out_dir.c_str());
      };
      exit_code = gss::app::train_cells(ctx, cfg, run, *world);
      return;
    }
    gss::Trainer trainer(ctx, cfg, resume || eval_only);
    if (eval_only && !trainer.resumed())
      throw gss::InputError("--eval-only: " + (fs::path(cfg.out_dir) / "checkpoint").string() + " does not exist");
    std::fprintf(stderr, "gsscale-train: %zu views (%zu test), %u Gaussians, scene scale %.3f, device %s%s\n",
                 trainer.dataset().size(), trainer.dataset().test_views().size(), trainer.gaussian_count(),
                 trainer.scene_scale(), ctx.device().label.c_str(),
                 trainer.resumed() ? (", resumed at step " + std::to_string(trainer.step_count())).c_str() : "");
    if (!trainer.resumed() && (cfg.random_init || trainer.dataset().points().size() == 0))
      std::fprintf(stderr, "gsscale-train: %s: %u random initial Gaussians in a cube of half-size %g x the "
                           "cameras' distance about where they look (--init-points, --init-extent)\n",
                   cfg.random_init ? "--random-init" : "the capture has no initial points", cfg.random_init_points,
                   double(cfg.random_init_extent));

    if (!eval_only)
      std::fprintf(stderr, "gsscale-train: schedule for %d steps%s: %s\n", cfg.iterations,
                   cfg.iterations < gss::kRecipeIterations ? " (the 30000-step recipe scaled)" : "",
                   gss::describe(schedule).c_str());
    if (eval_only) {
      const gss::EvalResult r = trainer.evaluate();
      note_lpips(r, cfg.eval_lpips);
      trainer.write_metrics(r, 0.0);
      std::printf("%s\n", eval_summary(r).c_str());
      return;
    }
    // Ctrl-C / SIGTERM: finish the current step, write a checkpoint, exit 130.
    std::signal(SIGINT, request_stop);
    std::signal(SIGTERM, request_stop);
    const auto report = [&](const gss::EvalResult& r) {
      note_lpips(r, cfg.eval_lpips);
      std::printf("%s; wrote %s\n", eval_summary(r).c_str(), cfg.out_dir.c_str());
    };
    if (run_trainer(trainer, "", report) == gss::TrainOutcome::interrupted) {
      std::fprintf(stderr, "gsscale-train: interrupted at step %d; checkpoint written to %s/checkpoint "
                   "(continue with --resume)\n", trainer.step_count(), cfg.out_dir.c_str());
      exit_code = 130;
    }
  });
  // An error outside train_cells' collective phases (flags, the device) on one rank of several: the
  // others would wait for it, so the job ends here.
  if (rc != 0 && world) world->abort(rc);
  return rc != 0 ? rc : exit_code;
}
