// The trainer end to end on a small real capture (statuette at 1/8 resolution): the loss falls,
// runs are bit-identical, and a resumed run continues exactly where the interrupted one stopped.
#include <algorithm>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <set>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "core/image_decode.h"
#include "gsscale/dataset.h"
#include "gsscale/errors.h"
#include "gsscale/evaluate.h"
#include "gsscale/ledger.h"
#include "runtime/kernel_sources.h"
#include "support/device.h"
#include "support/input_error.h"
#include "support/scoped_env.h"
#include "support/test_data.h"
#include "train/checkpoint_files.h"
#include "train/trainer.h"

using namespace gss;
namespace fs = std::filesystem;

namespace {

// A short schedule that densifies, resets opacity and raises the SH degree within a few dozen steps.
TrainConfig small_config(const std::string& data, const std::string& out) {
  TrainConfig c;
  c.data_dir = data;
  c.out_dir = out;
  c.downscale = 8;
  c.iterations = 40;
  c.sh_degree = 1;
  c.sh_degree_interval = 10;
  c.densify.refine_start = 5;
  c.densify.refine_every = 10;
  c.densify.reset_every = 25;
  c.densify.refine_stop = 35;
  c.image_cache_bytes = 64 << 20;
  return c;
}

// ../shared is read-only and downscaling writes images_8 next to the images: work on a copy.
std::string writable_copy(const std::string& src, const std::string& name) {
  const fs::path dst = test::scratch_dir(name);
  fs::copy(src, dst, fs::copy_options::recursive | fs::copy_options::overwrite_existing);
  return dst.string();
}

// A copy of the statuette under `name` with a one-step checkpoint in <copy>/out/checkpoint; returns the copy.
std::string one_step_checkpoint(const std::string& src, const std::string& name) {
  const std::string data = writable_copy(src, name);
  Trainer t(test::context(), small_config(data, data + "/out"));
  t.step();
  t.save_checkpoint();
  return data;
}

bool same_bits(const GaussianSet& a, const GaussianSet& b) {
  return a.means == b.means && a.quats == b.quats && a.log_scales == b.log_scales &&
         a.opacity_logits == b.opacity_logits && a.sh_coeffs == b.sh_coeffs;
}

}  // namespace

TEST_CASE("training the statuette raises held-out PSNR", "[train][e2e]") {
  GSS_REQUIRE_SHARED(src, "colmap/statuette");
  const std::string data = writable_copy(src, "gss_trainer_psnr");
  TrainConfig config = small_config(data, data + "/out");
  // Densifying this early costs PSNR for a few dozen steps (clones double up), so it is off here; the
  // resume test below densifies.
  config.densify.refine_start = 1000;
  config.densify.reset_every = 1000;
  Trainer trainer(test::context(), config);
  const EvalResult before = trainer.evaluate();
  for (int i = 0; i < 40; ++i) REQUIRE(std::isfinite(trainer.step().loss));
  const EvalResult after = trainer.evaluate();
  INFO("test PSNR before " << before.psnr << " dB, after 40 steps " << after.psnr << " dB");
  REQUIRE(after.views.size() == 3);
  CHECK(after.psnr > before.psnr + 2.0);
  CHECK(after.ssim > before.ssim);
}

TEST_CASE("evaluate_model scores a trained model on the test views exactly as the trainer does", "[train][e2e]") {
  GSS_REQUIRE_SHARED(src, "colmap/statuette");
  const std::string data = writable_copy(src, "gss_trainer_evaluate_model");
  TrainConfig config = small_config(data, data + "/out");
  config.background = {0.2f, 0.4f, 0.6f};
  config.sh_degree_interval = 5;  // SH band 1 active from step 5, so the view direction matters
  Trainer trainer(test::context(), config);
  for (int i = 0; i < 12; ++i) trainer.step();
  const EvalResult own = trainer.evaluate();
  const GaussianSet model = trainer.gaussians();
  EvalOptions options;
  options.background = config.background;
  options.sh_degree = config.sh_degree;
  const Dataset dataset = Dataset::open(data, dataset_options(config));
  const EvalResult other = evaluate_model(test::context(), dataset, model, options);
  REQUIRE(other.views.size() == own.views.size());
  REQUIRE(own.views.size() == 3);
  CHECK(other.gaussians == model.size());
  CHECK(other.step == 0);
  for (size_t v = 0; v < own.views.size(); ++v) {
    CHECK(other.views[v].name == own.views[v].name);
    CHECK(other.views[v].psnr == own.views[v].psnr);  // same floats uploaded, same kernels: same bits
    CHECK(other.views[v].ssim == own.views[v].ssim);
  }
  // The background is part of the score: another one changes it.
  options.background = {0.f, 0.f, 0.f};
  CHECK(evaluate_model(test::context(), dataset, model, options).psnr != own.psnr);
}

TEST_CASE("two training runs with the same seed give identical bits, a resumed run matches", "[train][e2e]") {
  GSS_REQUIRE_SHARED(src, "colmap/statuette");
  const std::string data = writable_copy(src, "gss_trainer_resume");
  GaussianSet straight;
  {
    Trainer a(test::context(), small_config(data, data + "/a"));
    const uint32_t initial = a.gaussian_count();
    bool grew = false;
    while (a.step_count() < 40) {
      const StepStats s = a.step();
      grew = grew || s.densify.cloned + s.densify.split > 0;
    }
    CHECK(grew);
    CHECK(a.gaussian_count() != initial);
    straight = a.gaussians();
  }
  {
    Trainer b(test::context(), small_config(data, data + "/b"));
    while (b.step_count() < 40) b.step();
    CHECK(same_bits(b.gaussians(), straight));
  }
  {
    Trainer c(test::context(), small_config(data, data + "/c"));
    while (c.step_count() < 17) c.step();  // mid-way between densifications
    c.save_checkpoint();
  }
  Trainer resumed(test::context(), small_config(data, data + "/c"), true);
  REQUIRE(resumed.resumed());
  CHECK(resumed.step_count() == 17);
  while (resumed.step_count() < 40) resumed.step();
  CHECK(same_bits(resumed.gaussians(), straight));
}

TEST_CASE("a gsscale run that splits its views resumes to the same bits", "[train][e2e][split]") {
  GSS_REQUIRE_SHARED(src, "colmap/statuette");
  const std::string data = writable_copy(src, "gss_trainer_split_resume");
  auto config = [&](const char* out) {
    TrainConfig c = small_config(data, data + out);
    c.offload = TrainConfig::Offload::gsscale;
    c.split_threshold = 0.01f;  // every view is rendered in two parts
    return c;
  };
  GaussianSet straight;
  {
    Trainer a(test::context(), config("/a"));
    uint32_t parts = 0;
    while (a.step_count() < 30) parts = std::max(parts, a.step().parts);
    CHECK(parts == 2);
    straight = a.gaussians();
  }
  {
    Trainer c(test::context(), config("/c"));
    while (c.step_count() < 17) c.step();
    c.save_checkpoint();
  }
  auto state = [&] {
    std::ifstream in(fs::path(data) / "c" / "checkpoint" / "state.json");
    return nlohmann::json::parse(in);
  };
  const nlohmann::json saved = state();
  REQUIRE(saved.contains("splits"));  // the views' parts travel with the checkpoint
  Trainer resumed(test::context(), config("/c"), true);
  REQUIRE(resumed.resumed());
  resumed.save_checkpoint();
  CHECK(state() == saved);
  while (resumed.step_count() < 30) resumed.step();
  CHECK(same_bits(resumed.gaussians(), straight));
}

TEST_CASE("a checkpoint from another format version or dataset is refused", "[train]") {
  GSS_REQUIRE_SHARED(src, "colmap/statuette");
  const std::string data = one_step_checkpoint(src, "gss_trainer_badckpt");
  const fs::path state = fs::path(data) / "out" / "checkpoint" / "state.json";
  std::string text;
  {
    std::ifstream in(state);
    text.assign(std::istreambuf_iterator<char>(in), {});
  }
  std::string bumped = text;
  const std::string version = "\"version\": " + std::to_string(kCheckpointFormatVersion);
  bumped.replace(bumped.find(version), version.size(), "\"version\": 99");
  std::ofstream(state) << bumped;
  CHECK_THROWS_WITH(Trainer(test::context(), small_config(data, data + "/out"), true),
                    Catch::Contains("state.json") && Catch::Contains("version 99"));
  std::string other = text;
  other.replace(other.find("\"dataset\": \""), 12, "\"dataset\": \"other ");
  std::ofstream(state) << other;
  CHECK_THROWS_WITH(Trainer(test::context(), small_config(data, data + "/out"), true),
                    Catch::Contains("another dataset"));
}

// One exception type for one kind of failure: a checkpoint that is damaged or does not fit the run is a
// gss::InputError (exit code 2 in gsscale-train) in the device-resident mode and in gsscale mode, which
// reads the appearance tensors into host memory on a path of its own.
TEST_CASE("a damaged checkpoint is an InputError in every offload mode", "[train]") {
  GSS_REQUIRE_SHARED(src, "colmap/statuette");
  const std::string data = one_step_checkpoint(src, "gss_trainer_damaged_ckpt");
  const fs::path ckpt = fs::path(data) / "out" / "checkpoint";
  const fs::path pristine = fs::path(data) / "pristine";
  fs::copy(ckpt, pristine, fs::copy_options::recursive);
  auto restore = [&] {
    fs::remove_all(ckpt);
    fs::copy(pristine, ckpt, fs::copy_options::recursive);
  };
  const std::vector<std::pair<std::string, std::function<void()>>> damages = {
      {"opacity_logits.npy",
       [&] { fs::resize_file(ckpt / "opacity_logits.npy", fs::file_size(ckpt / "opacity_logits.npy") / 2); }},
      {"sh_exp_avg.npy",
       [&] { fs::copy_file(ckpt / "means.npy", ckpt / "sh_exp_avg.npy", fs::copy_options::overwrite_existing); }},
      {"means.npy", [&] { fs::remove(ckpt / "means.npy"); }},
      {"state.json", [&] { std::ofstream(ckpt / "state.json") << "{"; }},
  };
  for (const TrainConfig::Offload mode : {TrainConfig::Offload::none, TrainConfig::Offload::gsscale}) {
    for (const auto& [file, damage] : damages) {
      INFO("offload " << int(mode) << ", damaged " << file);
      restore();
      damage();
      TrainConfig c = small_config(data, data + "/out");
      c.offload = mode;
      test::require_input_error([&] { Trainer(test::context(), c, true); }, {file});
    }
    INFO("offload " << int(mode) << ", another SH degree");
    restore();
    TrainConfig c = small_config(data, data + "/out");
    c.offload = mode;
    c.sh_degree = 2;
    test::require_input_error([&] { Trainer(test::context(), c, true); }, {"has SH degree 1", "asks for 2"});
  }
}

TEST_CASE("configuration errors name the TrainConfig field, not a command-line flag", "[train]") {
  TrainConfig c;
  c.data_dir = "unused";
  c.iterations = -1;
  CHECK_THROWS_AS(Trainer(test::context(), c), InputError);
  CHECK_THROWS_WITH(Trainer(test::context(), c), "TrainConfig::iterations must be >= 0");
  c.iterations = 1;
  c.sh_degree = 4;
  CHECK_THROWS_WITH(Trainer(test::context(), c), "TrainConfig::sh_degree must be in 0..3");
}

// Visible-subset rendering, the deferred exact host Adam with parameter forwarding, and densification with
// the appearance brought back to the device must all leave the math unchanged: the same bits.
TEST_CASE("gsscale and baseline offloading train the same model as the device-resident mode",
          "[train][e2e][offload]") {
  GSS_REQUIRE_SHARED(src, "colmap/statuette");
  const std::string data = writable_copy(src, "gss_trainer_offload");
  auto run = [&](TrainConfig::Offload mode, bool forwarding, DeferredMode deferred, const char* out) {
    TrainConfig c = small_config(data, data + out);
    c.offload = mode;
    c.forwarding = forwarding;
    c.deferred = deferred;
    c.split_threshold = 0;  // rendering in parts changes the order of float sums (test_image_split.cpp)
    Trainer t(test::context(), c);
    uint32_t min_visible = t.gaussian_count();
    while (t.step_count() < 40) min_visible = std::min(min_visible, t.step().visible);
    if (mode != TrainConfig::Offload::none) CHECK(min_visible < t.gaussian_count());  // subsets travel
    // gsscale evaluates from the visible rows of each test view, the other modes from the resident model.
    const EvalResult eval = t.evaluate();
    return std::make_pair(t.gaussians(), eval);
  };
  const auto [resident, resident_eval] = run(TrainConfig::Offload::none, true, DeferredMode::exact, "/none");
  for (const auto& [mode, deferred, out] :
       {std::make_tuple(TrainConfig::Offload::gsscale, DeferredMode::exact, "/gsscale"),
        std::make_tuple(TrainConfig::Offload::baseline, DeferredMode::dense, "/baseline")}) {
    const auto [model, eval] = run(mode, true, deferred, out);
    CHECK(same_bits(model, resident));
    REQUIRE(eval.views.size() == resident_eval.views.size());
    for (size_t i = 0; i < eval.views.size(); ++i) {
      CHECK(eval.views[i].psnr == resident_eval.views[i].psnr);
      CHECK(eval.views[i].ssim == resident_eval.views[i].ssim);
    }
  }
}

// The thread schedule of the host Adam (train/host_threads.h): its teams come from the cores a CPU
// device's threads leave free, and neither the team sizes, the idle priority nor forwarding change a bit.
TEST_CASE("the host Adam's thread split follows the cores and the device", "[train][offload][threads]") {
  DeviceInfo cpu;
  cpu.type = CL_DEVICE_TYPE_CPU;
  const int cores = available_cores();
  REQUIRE(cores >= 1);
  cpu.compute_units = uint32_t(cores);
  HostThreadSplit s = host_thread_split(cpu, 0, false);
  CHECK(s.cores == cores);
  CHECK(s.device_threads == cores);
  CHECK(s.overlap == 1);  // PoCL holds every core: one thread, never a team that oversubscribes them
  CHECK(s.serial == cores);
  cpu.compute_units = 1;
  CHECK(host_thread_split(cpu, 0, false).overlap == std::max(1, cores - 1));
  DeviceInfo gpu;
  gpu.type = CL_DEVICE_TYPE_GPU;
  gpu.compute_units = 132;
  s = host_thread_split(gpu, 0, true);
  CHECK(s.device_threads == 0);
  CHECK(s.overlap == cores);
  CHECK(s.idle_priority);
  CHECK(host_thread_split(gpu, 3, false).overlap == 3);
}

TEST_CASE("gsscale trains the same bits whatever the host Adam's threads and priority", "[train][e2e][offload][threads]") {
  GSS_REQUIRE_SHARED(src, "colmap/statuette");
  const std::string data = writable_copy(src, "gss_trainer_host_threads");
  // serial: the team of the host Adam applied in the step (0 = every core).
  auto run = [&](int host_threads, bool idle, bool forwarding, int serial, const char* out) {
    TrainConfig c = small_config(data, data + out);
    c.offload = TrainConfig::Offload::gsscale;
    c.iterations = 30;
    c.host_threads = host_threads;
    c.host_idle_priority = idle;
    c.forwarding = forwarding;
    Trainer t(test::context(), c);
    t.impl().set_host_schedule(forwarding, host_threads, idle, serial);
    const HostThreadSplit s = t.impl().host_thread_split();
    CHECK(s.overlap ==
          (host_threads > 0 ? host_threads : host_thread_split(test::context().device(), 0, idle).overlap));
    CHECK(s.serial == (serial > 0 ? serial : available_cores()));
    while (t.step_count() < 30) t.step();
    return t.gaussians();
  };
  const GaussianSet one = run(1, false, true, 1, "/h1");
  CHECK(same_bits(run(3, true, true, 3, "/h3-idle"), one));
  // Without forwarding the same host Adam runs in the step instead of under the device work: the same bits.
  CHECK(same_bits(run(0, false, false, 1, "/no-forwarding-s1"), one));
  CHECK(same_bits(run(0, false, false, 3, "/no-forwarding-s3"), one));
}

// Baseline densification runs on a device copy of the host model: a densify_step that throws (here
// densify.cl fails to build, from a broken copy of the kernels) must leave the host model and the mode as
// they were, never the device-resident path training on silently.
TEST_CASE("a baseline densification that throws keeps the host model and the mode", "[train][offload]") {
  GSS_REQUIRE_SHARED(src, "colmap/statuette");
  const std::string data = writable_copy(src, "gss_trainer_densify_throws");
  const fs::path kernels = test::scratch_dir("gss_trainer_broken_densify_cl");
  for (const KernelSource& k : embedded_kernel_sources()) {
    std::ofstream out(kernels / std::string(k.name), std::ios::binary);
    out << k.text << (k.name == "densify.cl" ? "\nthis is not OpenCL C;\n" : "");
  }
  Context ctx;  // a program cache of its own, so densify.cl is built from the broken copy
  auto held = [&](Residency r, const std::string& owner) {
    uint64_t bytes = 0;
    for (const Ledger::Holder& h : ctx.ledger().holders(r))
      if (h.owner == owner) bytes += h.bytes;
    return bytes;
  };
  TrainConfig c = small_config(data, data + "/out");
  c.offload = TrainConfig::Offload::baseline;
  c.densify.refine_start = 1;
  c.densify.refine_every = 2;  // the first refine comes after step 2
  Trainer t(ctx, c);
  const uint32_t n = t.gaussian_count();
  {
    const test::ScopedEnv broken("GSS_KERNEL_DIR", kernels.string());
    REQUIRE(t.step().step == 1);  // baseline mode builds no densify.cl kernel before its first refine
    const uint64_t host_model = held(Residency::mapped_host, "host model");
    REQUIRE(host_model > 0);
    REQUIRE(held(Residency::device, "gaussians") == 0);
    for (int attempt = 0; attempt < 2; ++attempt) {  // the failed step, then the next step()
      CHECK_THROWS_WITH(t.step(), Catch::Contains("densify.cl"));
      CHECK(t.step_count() == 1);
      CHECK(t.gaussian_count() == n);
      CHECK(held(Residency::mapped_host, "host model") == host_model);  // the host model is the model
      CHECK(held(Residency::device, "gaussians") == 0);                 // and no device-resident copy
      CHECK(held(Residency::device, "adam") == 0);
    }
  }
  // The kernels mended, the run goes on in baseline mode.
  const StepStats s = t.step();
  CHECK(s.step == 2);
  CHECK(s.densify.before == n);
  CHECK(held(Residency::device, "gaussians") == 0);
  CHECK(held(Residency::mapped_host, "host model") > 0);
  const GaussianSet g = t.gaussians();
  CHECK(g.size() == t.gaussian_count());
  CHECK(std::all_of(g.means.begin(), g.means.end(), [](float v) { return std::isfinite(v); }));
}

TEST_CASE("50 steps on the undistorted book capture lower the loss", "[train][e2e]") {
  GSS_REQUIRE_SHARED(src, "colmap/book/undistorted");
  const std::string data = writable_copy(src, "gss_trainer_book");
  TrainConfig c = small_config(data, data + "/out");
  c.iterations = 50;
  c.densify.refine_start = 1000;  // a smoke test of the plain optimisation: no densification, no reset
  c.densify.reset_every = 1000;
  Trainer trainer(test::context(), c);
  double first = 0, last = 0;
  for (int i = 0; i < 50; ++i) {
    const StepStats s = trainer.step();
    REQUIRE(std::isfinite(s.loss));
    if (i < 10) first += s.loss / 10;
    if (i >= 40) last += s.loss / 10;
  }
  INFO("mean loss of steps 1-10: " << first << ", of steps 41-50: " << last);
  CHECK(last < 0.8 * first);
}

TEST_CASE("the step timeline records every recorded step's device commands, transfers and host optimizer", "[train][e2e]") {
  GSS_REQUIRE_SHARED(src, "colmap/statuette");
  const std::string data = writable_copy(src, "gss_trainer_timeline");
  TrainConfig c = small_config(data, data + "/out");
  c.iterations = 4;
  c.offload = TrainConfig::Offload::gsscale;
  c.timeline_path = data + "/out/timeline.json";
  c.timeline_steps = 3;
  Trainer t(test::context(), c);
  REQUIRE(t.train() == TrainOutcome::finished);
  // The gsscale mode keeps the context's buffer pool off while it lives: nothing released is held.
  CHECK(test::context().ledger().pooled(Residency::device) == 0);
  std::ifstream in(c.timeline_path);
  REQUIRE(in);
  const nlohmann::json j = nlohmann::json::parse(in);
  REQUIRE(j.at("steps").size() == 3);
  for (int s = 0; s < 3; ++s) {
    const nlohmann::json& step = j["steps"][s];
    CHECK(step.at("step") == s + 1);
    std::set<std::string> lanes, names;
    for (const nlohmann::json& span : step.at("spans")) {
      lanes.insert(span.at("lane").get<std::string>());
      names.insert(span.at("name").get<std::string>());
      CHECK(span.at("start_ms").get<double>() <= span.at("end_ms").get<double>());
    }
    CHECK(lanes.count("device compute"));
    CHECK(lanes.count("transfer"));
    CHECK(names.count("raster_fwd"));
    if (s > 0) CHECK(lanes.count("host optimizer"));  // the previous step's Adam (step 1 has none pending)
  }
}

TEST_CASE("coarse to fine: reduced views first, full size later, the offload modes agree, splits resume", "[train][e2e]") {
  GSS_REQUIRE_SHARED(src, "colmap/statuette");
  const std::string data = writable_copy(src, "gss_trainer_coarse_to_fine");
  auto config = [&](const char* out, TrainConfig::Offload offload) {
    TrainConfig c = small_config(data, data + out);
    c.num_downscales = 2;
    c.resolution_schedule = 5;  // steps 0..4 at 1/4, 5..9 at 1/2, then full size
    c.offload = offload;
    c.split_threshold = 0;  // whole views: the modes give the same bits
    c.eval_lpips = false;
    return c;
  };
  Trainer none(test::context(), config("/none", TrainConfig::Offload::none));
  Trainer::Impl& impl = none.impl();
  CHECK(impl.training_reduction(0) == 4);
  CHECK(impl.training_reduction(4) == 4);
  CHECK(impl.training_reduction(5) == 2);
  CHECK(impl.training_reduction(10) == 1);
  const Dataset::View& v = none.dataset().view(1);
  const Trainer::Impl::TrainingView quarter = impl.training_view(1, 0);
  CHECK(quarter.camera.width == (v.camera.width + 2) / 4);
  CHECK(quarter.camera.height == (v.camera.height + 2) / 4);
  CHECK(quarter.camera.fx == v.camera.fx * 0.25f);
  CHECK(quarter.camera.cy == v.camera.cy * 0.25f);
  CHECK(quarter.target->pixels ==
        resize_area(none.dataset().image(1), quarter.camera.width, quarter.camera.height).pixels);
  CHECK(impl.training_view(1, 3).target == quarter.target);  // kept for the next visit
  const Trainer::Impl::TrainingView full = impl.training_view(1, 10);
  CHECK(full.camera.width == v.camera.width);
  CHECK(full.target->pixels == none.dataset().image(1).pixels);

  Trainer gsscale(test::context(), config("/gsscale", TrainConfig::Offload::gsscale));
  for (int i = 0; i < 14; ++i) {
    REQUIRE(std::isfinite(none.step().loss));
    gsscale.step();
  }
  CHECK(same_bits(none.gaussians(), gsscale.gaussians()));
}

// The gsscale step culls from a spatial index (render/cull_index.h) unless GSS_CULL_INDEX=0: the visible
// sets are the brute force's, so training gives the same bits, through densification (the model changes
// size), split views (parts culled with windows), a resume and evaluation.
TEST_CASE("gsscale trains the same bits with the cull index as with the brute-force cull", "[train][e2e][cull]") {
  GSS_REQUIRE_SHARED(src, "colmap/statuette");
  const std::string data = writable_copy(src, "gss_trainer_cull_index");
  auto config = [&](const char* out) {
    TrainConfig c = small_config(data, data + out);
    c.offload = TrainConfig::Offload::gsscale;
    c.split_threshold = 0.05f;  // most views are rendered in parts
    c.eval_lpips = false;
    return c;
  };
  GaussianSet brute;
  EvalResult brute_eval;
  uint32_t parts = 0;
  {
    const test::ScopedEnv off("GSS_CULL_INDEX", "0");
    Trainer t(test::context(), config("/brute"));
    const uint32_t initial = t.gaussian_count();
    while (t.step_count() < 30) parts = std::max(parts, t.step().parts);
    CHECK(t.gaussian_count() != initial);
    CHECK(t.impl().cull_index().stats().culls == 0);  // every cull was the brute force
    brute = t.gaussians();
    brute_eval = t.evaluate();
  }
  CHECK(parts == 2);
  {
    const test::ScopedEnv on("GSS_CULL_INDEX", "1");
    {
      Trainer t(test::context(), config("/index"));
      while (t.step_count() < 17) t.step();
      t.save_checkpoint();
    }
    Trainer resumed(test::context(), config("/index"), true);
    REQUIRE(resumed.resumed());
    while (resumed.step_count() < 30) resumed.step();
    CHECK(same_bits(resumed.gaussians(), brute));
    const CullIndex::Stats& index = resumed.impl().cull_index().stats();
    CHECK(index.culls > 13);   // whole views and parts from the index
    CHECK(index.builds >= 2);  // on the first cull after the resume, after each densification
    CHECK(index.refits > 0);
    CHECK(index.recycled_slot_maps > 0);  // a step's slot map reused by the next step's cull
    const EvalResult eval = resumed.evaluate();
    REQUIRE(eval.views.size() == brute_eval.views.size());
    for (size_t i = 0; i < eval.views.size(); ++i) {
      CHECK(eval.views[i].psnr == brute_eval.views[i].psnr);
      CHECK(eval.views[i].ssim == brute_eval.views[i].ssim);
    }
  }
}

TEST_CASE("gsscale trains the same bits reading the staged rows in place as uploading them", "[train][e2e][offload]") {
  GSS_REQUIRE_SHARED(src, "colmap/statuette");
  const std::string data = writable_copy(src, "gss_trainer_zero_copy");
  // Forced either way, whatever the device reports: wrapping host memory is correct on every driver, and
  // only a device that shares host memory (PoCL's CPU device) saves the copies.
  auto run = [&](bool zero_copy, const char* out) {
    bool& flag = test::context().impl().zero_copy;
    struct Restore {
      bool& flag;
      bool was;
      ~Restore() { flag = was; }
    } restore{flag, flag};
    flag = zero_copy;
    TrainConfig c = small_config(data, data + out);
    c.offload = TrainConfig::Offload::gsscale;
    c.iterations = 24;         // through two densifications
    c.split_threshold = 1.0f;  // whole views: the path that reads the rows in place
    Trainer t(test::context(), c);
    uint32_t parts = 0;
    while (t.step_count() < 24) parts = std::max(parts, t.step().parts);
    CHECK(parts == 1);
    return t.gaussians();
  };
  const GaussianSet uploaded = run(false, "/uploaded");
  CHECK(same_bits(run(true, "/in-place"), uploaded));
}
