// Novel-view quality: a model trained on a synthetic capture is scored from poses it never saw (another
// camera ring of the same scene), worst view as well as mean. Floaters hide in training and test views
// near training poses but show from new ones: a background-coloured haze in front of one camera costs that
// view 5 dB (the 0.5-grey background of the old demo: worst 23.7 dB against a mean of 28.7 here).
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "gsscale/evaluate.h"
#include "gsscale/synth.h"
#include "gsscale/train_config.h"
#include "gsscale/trainer.h"
#include "support/device.h"
#include "support/test_data.h"

namespace fs = std::filesystem;
using namespace gss;

TEST_CASE("quality: the synthetic object is clean from 17 poses it never trained on", "[train][quality]") {
  const fs::path dir = test::scratch_dir("novel_views");
  synth::SynthOptions o;
  o.scene = "object";
  o.seed = 3;
  o.width = 128;
  o.height = 96;
  o.effects = "-sky";
  o.views = 24;
  o.out_dir = (dir / "capture").string();
  const synth::SynthReport capture = synth::generate_capture(o);
  REQUIRE(capture.background.has_value());
  o.views = 17;  // the same scene and sphere cap, other poses
  o.out_dir = (dir / "novel").string();
  synth::generate_capture(o);
  const std::array<float, 3> background = {float((*capture.background)[0]), float((*capture.background)[1]),
                                           float((*capture.background)[2])};

  TrainConfig config;
  config.data_dir = (dir / "capture").string();
  config.out_dir = (dir / "run").string();
  config.iterations = 1000;
  set_schedule(config, recipe_schedule(config.iterations));
  config.background = background;
  config.eval_lpips = false;
  Trainer trainer(test::context(), config);
  REQUIRE(trainer.train() == TrainOutcome::finished);
  const GaussianSet model = trainer.gaussians();

  DatasetOptions novel_options;
  novel_options.test_every = 1;  // every view of the other ring is scored
  novel_options.background = background;
  const Dataset novel = Dataset::open((dir / "novel").string(), novel_options);
  EvalOptions eval;
  eval.background = background;
  eval.lpips = false;
  const EvalResult r = evaluate_model(test::context(), novel, model, eval);
  REQUIRE(r.views.size() == 17);
  const ViewMetrics& worst = *std::min_element(r.views.begin(), r.views.end(),
                                               [](const ViewMetrics& a, const ViewMetrics& b) { return a.psnr < b.psnr; });
  INFO("novel views: mean " << r.psnr << " dB, worst " << worst.name << " " << worst.psnr << " dB, " << model.size()
                            << " Gaussians");
  // Measured 34.2 dB, worst 2.0 below (docs/quality.md).
  CHECK(r.psnr > 32.0);
  CHECK(worst.psnr >= r.psnr - 3.0);
  // No Gaussian larger than the too-big prune's bound: the schedule's reset brings that prune into a
  // 1000-step run.
  float largest = 0;
  for (float l : model.log_scales) largest = std::max(largest, std::exp(l));
  CHECK(largest <= 0.1f * trainer.scene_scale());
  fs::remove_all(dir);
}
