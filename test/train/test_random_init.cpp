// Random initialisation for captures without points: the cloud (count, box, colours, determinism), the
// cube about the cameras' focus, and the trainer using it (a Blender capture, random_init on a COLMAP one, a resumed
// run that must not draw again).
#include <catch2/catch.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "core/colmap.h"
#include "core/colmap_write.h"
#include "gsscale/errors.h"
#include "gsscale/evaluate.h"
#include "gsscale/image.h"
#include "support/device.h"
#include "support/test_data.h"
#include "train/init.h"
#include "train/spatial_order.h"
#include "train/trainer.h"

namespace fs = std::filesystem;

namespace {

// A camera at `eye` looking at `target` (OpenCV axes, +Z world up where possible).
gss::Camera camera_looking_at(const std::array<float, 3>& eye, const std::array<float, 3>& target) {
  double f[3], up[3] = {0, 0, 1};
  double n = 0;
  for (int k = 0; k < 3; ++k) {
    f[k] = double(target[size_t(k)]) - eye[size_t(k)];
    n += f[k] * f[k];
  }
  for (double& v : f) v /= std::sqrt(n);
  double r[3] = {f[1] * up[2] - f[2] * up[1], f[2] * up[0] - f[0] * up[2], f[0] * up[1] - f[1] * up[0]};
  const double rn = std::sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
  for (double& v : r) v /= rn;
  const double d[3] = {f[1] * r[2] - f[2] * r[1], f[2] * r[0] - f[0] * r[2], f[0] * r[1] - f[1] * r[0]};  // down
  const double* rows[3] = {r, d, f};
  gss::Camera cam;
  for (int i = 0; i < 3; ++i) {
    double t = 0;
    for (int k = 0; k < 3; ++k) {
      cam.viewmat[size_t(i * 4 + k)] = float(rows[i][k]);
      t -= rows[i][k] * eye[size_t(k)];
    }
    cam.viewmat[size_t(i * 4 + 3)] = float(t);
  }
  cam.viewmat[15] = 1.0f;
  return cam;
}

gss::Camera camera_at(const std::array<float, 3>& c) {
  gss::Camera cam;  // identity rotation, centre c: t = -c
  for (int r = 0; r < 3; ++r) {
    cam.viewmat[r * 5] = 1.0f;
    cam.viewmat[r * 4 + 3] = -c[size_t(r)];
  }
  cam.viewmat[15] = 1.0f;
  return cam;
}

// A Blender capture of four 24x24 views around the origin (three train, one test), cameras between
// (-3, -3, 0.5) and (3, 3, 2).
fs::path blender_capture(const std::string& tag) {
  const fs::path dir = gss::test::scratch_dir("gss_test_random_init_" + tag);
  const std::array<double, 3> eyes[4] = {{3, 0, 0.5}, {0, 3, 1}, {-3, 0, 2}, {0, -3, 1}};
  std::ostringstream train, test;
  for (int i = 0; i < 4; ++i) {
    const auto& e = eyes[i];
    const double n = std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
    const double f[3] = {-e[0] / n, -e[1] / n, -e[2] / n};                     // forward
    const double rl = std::sqrt(f[0] * f[0] + f[1] * f[1]);
    const double r[3] = {f[1] / rl, -f[0] / rl, 0};                            // forward x +Z
    const double u[3] = {r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0]};
    std::ostringstream m;
    m.precision(17);
    m << "[[" << r[0] << "," << u[0] << "," << -f[0] << "," << e[0] << "],[" << r[1] << "," << u[1] << "," << -f[1]
      << "," << e[1] << "],[" << r[2] << "," << u[2] << "," << -f[2] << "," << e[2] << "],[0,0,0,1]]";
    std::ostringstream& out = i == 3 ? test : train;
    out << (out.tellp() > 0 ? "," : "") << "{\"file_path\": \"./" << (i == 3 ? "test" : "train") << "/r_" << i
        << "\", \"transform_matrix\": " << m.str() << "}";
    gss::Image img;
    img.width = img.height = 24;
    img.channels = 4;
    img.pixels.assign(24 * 24 * 4, 0.0f);
    for (size_t p = 0; p < 24 * 24; ++p)
      if (p % 24 > 8 && p % 24 < 16 && p / 24 > 8 && p / 24 < 16) {
        img.pixels[p * 4 + 0] = 0.8f;
        img.pixels[p * 4 + 3] = 1.0f;
      }
    fs::create_directories(dir / (i == 3 ? "test" : "train"));
    gss::write_image((dir / (i == 3 ? "test" : "train") / ("r_" + std::to_string(i) + ".png")).string(), img);
  }
  std::ofstream(dir / "transforms_train.json") << "{\"camera_angle_x\": 0.8, \"frames\": [" << train.str() << "]}";
  std::ofstream(dir / "transforms_test.json") << "{\"camera_angle_x\": 0.8, \"frames\": [" << test.str() << "]}";
  return dir;
}

gss::TrainConfig small_config(const fs::path& data, const std::string& out) {
  gss::TrainConfig c;
  c.data_dir = data.string();
  c.out_dir = (data / out).string();
  c.iterations = 3;
  c.sh_degree = 0;
  c.background = {1, 1, 1};
  c.random_init_points = 400;
  return c;
}

}  // namespace

TEST_CASE("init: random_point_cloud is deterministic, inside the box, with colours of the whole range", "[train]") {
  const std::array<float, 3> lo{-1, 0, 2}, hi{1, 0.5f, 3};
  const gss::PointCloud a = gss::random_point_cloud(2000, lo, hi, 42);
  const gss::PointCloud b = gss::random_point_cloud(2000, lo, hi, 42);
  REQUIRE(a.size() == 2000);
  REQUIRE(a.rgb.size() == 2000);
  CHECK(a.xyz == b.xyz);
  CHECK(a.rgb == b.rgb);
  CHECK(a.xyz == gss::random_points_in_bounds(2000, lo, hi, 42));  // the positions are Inria's uniform box
  int low = 255, high = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      CHECK(a.xyz[i][size_t(k)] >= lo[size_t(k)]);
      CHECK(a.xyz[i][size_t(k)] <= hi[size_t(k)]);
      low = std::min<int>(low, a.rgb[i][size_t(k)]);
      high = std::max<int>(high, a.rgb[i][size_t(k)]);
    }
  }
  CHECK(low < 5);
  CHECK(high > 250);
  const gss::PointCloud c = gss::random_point_cloud(2000, lo, hi, 43);
  CHECK(c.xyz != a.xyz);
  CHECK(c.rgb != a.rgb);
}

TEST_CASE("init: random points go in a cube about the point the cameras look at", "[train]") {
  // Six cameras on a circle of radius 5 about (1, 2, 3), tilted up and down, all aimed at it.
  const std::array<float, 3> target{1, 2, 3};
  std::vector<gss::Camera> ring;
  for (int i = 0; i < 6; ++i) {
    const double a = i * 1.0471975511965976;
    ring.push_back(camera_looking_at({float(1 + 5 * std::cos(a)), float(2 + 5 * std::sin(a)), float(3 + (i % 2 ? 1 : -1))}, target));
  }
  const std::array<float, 3> focus = gss::camera_focus(ring);
  for (int k = 0; k < 3; ++k) CHECK(focus[size_t(k)] == Approx(target[size_t(k)]).margin(0.02));
  const auto [lo, hi] = gss::random_init_box(ring, 0.5f);
  const double half = 0.5 * std::sqrt(26.0);  // every camera is sqrt(5^2 + 1) from the target
  for (int k = 0; k < 3; ++k) {
    CHECK(lo[size_t(k)] == Approx(focus[size_t(k)] - half));
    CHECK(hi[size_t(k)] == Approx(focus[size_t(k)] + half));
  }

  // Parallel axes (a forward-facing row of cameras) have no common point ahead: the centres' mean.
  const std::vector<gss::Camera> row = {camera_at({-1, 2, 0}), camera_at({3, 2, 1}), camera_at({1, 4, -1})};
  const std::array<float, 3> mid = gss::camera_focus(row);
  CHECK(mid[0] == Approx(1.0f));
  CHECK(mid[1] == Approx(8.0f / 3));
  CHECK(mid[2] == Approx(0.0f).margin(1e-6));

  CHECK_THROWS_AS(gss::random_init_box({}, 1.0f), gss::InputError);
  CHECK_THROWS_AS(gss::random_init_box(ring, 0.0f), gss::InputError);
  CHECK_THROWS_AS(gss::random_init_box({camera_at({1, 1, 1})}, 1.0f), gss::InputError);  // a lone camera
}

TEST_CASE("trainer: a capture without points starts from random ones, the same for a seed", "[train]") {
  const fs::path dir = blender_capture("trainer");
  gss::TrainConfig config = small_config(dir, "a");
  config.spatial_order = false;  // Gaussian i is point i (the order has its own test below)
  gss::Trainer a(gss::test::context(), config);
  REQUIRE(a.gaussian_count() == 400);
  const gss::GaussianSet ga = a.gaussians();
  // The four cameras look at the origin (up to the pull towards their mean that keeps the focus
  // defined); their median distance to it is sqrt(10), a third of that the half-size.
  const auto [lo, hi] = gss::random_init_box(a.dataset().cameras(), config.random_init_extent);
  for (int k = 0; k < 3; ++k) {
    CHECK(0.5 * (lo[size_t(k)] + hi[size_t(k)]) == Approx(0.0).margin(0.005));
    CHECK(0.5 * (hi[size_t(k)] - lo[size_t(k)]) == Approx(std::sqrt(10.0) / 3).margin(0.005));
  }
  for (size_t i = 0; i < ga.size(); ++i)
    for (int k = 0; k < 3; ++k) {
      CHECK(ga.means[i * 3 + size_t(k)] >= lo[size_t(k)]);
      CHECK(ga.means[i * 3 + size_t(k)] <= hi[size_t(k)]);
    }
  // Inria's conversion of the random colours, as for SfM points: DC = (rgb - 0.5) / C0.
  const gss::PointCloud cloud = gss::random_point_cloud(400, lo, hi, config.seed);
  CHECK(ga.sh_coeffs[0] == Approx((cloud.rgb[0][0] / 255.0 - 0.5) / 0.28209479177387814));
  CHECK(ga.opacity_logits[0] == Approx(std::log(0.1 / 0.9)));

  config.out_dir = (dir / "b").string();
  gss::Trainer b(gss::test::context(), config);
  CHECK(b.gaussians().means == ga.means);
  config.seed += 1;
  config.out_dir = (dir / "c").string();
  gss::Trainer c(gss::test::context(), config);
  CHECK(c.gaussians().means != ga.means);

  config.random_init_extent = 0.5f;
  gss::Trainer d(gss::test::context(), config);
  const gss::GaussianSet gd = d.gaussians();
  for (size_t i = 0; i < gd.size(); ++i) CHECK(std::abs(gd.means[i * 3 + 2]) <= 0.5 * std::sqrt(10.0) + 1e-3);

  config.random_init_points = 0;
  CHECK_THROWS_AS(gss::Trainer(gss::test::context(), config), gss::InputError);
}

TEST_CASE("trainer: the initial Gaussians are the points in Morton order unless spatial_order is off", "[train]") {
  const fs::path dir = blender_capture("order");
  gss::TrainConfig config = small_config(dir, "in_order");
  config.spatial_order = false;
  const gss::GaussianSet points = gss::Trainer(gss::test::context(), config).gaussians();
  config.spatial_order = true;
  config.out_dir = (dir / "morton").string();
  const gss::GaussianSet ordered = gss::Trainer(gss::test::context(), config).gaussians();
  const gss::GaussianSet expected = gss::permuted(points, gss::morton_order(points.means));
  CHECK(ordered.means == expected.means);
  CHECK(ordered.log_scales == expected.log_scales);
  CHECK(ordered.quats == expected.quats);
  CHECK(ordered.opacity_logits == expected.opacity_logits);
  CHECK(ordered.sh_coeffs == expected.sh_coeffs);
  CHECK(ordered.means != points.means);  // 400 random points are not already in Morton order
}

TEST_CASE("trainer: a resumed run keeps its checkpoint's Gaussians and draws no new ones", "[train]") {
  const fs::path dir = blender_capture("resume");
  gss::TrainConfig config = small_config(dir, "out");
  gss::GaussianSet trained;
  {
    gss::Trainer first(gss::test::context(), config);
    REQUIRE(first.train() == gss::TrainOutcome::finished);
    trained = first.gaussians();
  }
  config.random_init_points = 50;  // a draw would give 50 Gaussians
  config.seed = 7;
  gss::Trainer resumed(gss::test::context(), config, /*resume=*/true);
  REQUIRE(resumed.resumed());
  CHECK(resumed.gaussian_count() == trained.size());
  CHECK(resumed.gaussians().means == trained.means);
}

TEST_CASE("trainer: random_init replaces a COLMAP capture's SfM points", "[train]") {
  const fs::path dir = gss::test::scratch_dir("gss_test_random_init_colmap");
  gss::ColmapModel m;
  gss::ColmapCamera cam;
  cam.id = 1;
  cam.model = "PINHOLE";
  cam.model_id = 1;
  cam.width = cam.height = 16;
  cam.params = {16, 16, 8, 8};
  m.cameras[1] = cam;
  for (uint32_t i = 0; i < 2; ++i) {
    gss::ColmapImage im;
    im.id = i + 1;
    im.camera_id = 1;
    im.name = "v" + std::to_string(i) + ".png";
    im.tvec[0] = i;  // two centres, so the box is not a point
    im.tvec[2] = 4;
    m.images.push_back(im);
    gss::Image img;
    img.width = img.height = 16;
    img.channels = 3;
    img.pixels.assign(16 * 16 * 3, 0.5f);
    fs::create_directories(dir / "images");
    gss::write_image((dir / "images" / im.name).string(), img);
  }
  gss::ColmapPoint p;
  p.id = 1;
  m.points.push_back(p);
  fs::create_directories(dir / "sparse" / "0");
  gss::write_colmap_binary(m, (dir / "sparse" / "0").string());

  gss::TrainConfig config = small_config(dir, "out");
  config.test_every = 0;
  CHECK(gss::Trainer(gss::test::context(), config).gaussian_count() == 1);  // the one SfM point
  config.random_init = true;
  CHECK(gss::Trainer(gss::test::context(), config).gaussian_count() == 400);
}

TEST_CASE("trainer: a random background composites an RGBA target each step, the evaluation keeps its own", "[train]") {
  const fs::path dir = blender_capture("random_background");
  gss::TrainConfig config = small_config(dir, "run");
  config.random_background = true;
  config.eval_lpips = false;
  gss::Trainer trainer(gss::test::context(), config);
  CHECK(trainer.dataset().image(0).channels == 4);  // the alpha is kept for the per-step compositing
  for (int i = 0; i < 3; ++i) CHECK(std::isfinite(trainer.step().loss));
  // Scored over the configured white, the same as a dataset composited on load.
  const gss::EvalResult own = trainer.evaluate();
  gss::DatasetOptions white;
  white.background = config.background;
  gss::EvalOptions options;
  options.background = config.background;
  options.sh_degree = config.sh_degree;
  options.lpips = false;
  const gss::EvalResult other =
      gss::evaluate_model(gss::test::context(), gss::Dataset::open(dir.string(), white), trainer.gaussians(), options);
  REQUIRE(own.views.size() == 1);
  CHECK(own.views[0].psnr == other.views[0].psnr);
  CHECK(own.views[0].ssim == other.views[0].ssim);
  // Another step's background: the training view's loss differs from a white-background run's.
  gss::TrainConfig plain = small_config(dir, "plain");
  plain.eval_lpips = false;
  gss::Trainer white_run(gss::test::context(), plain);
  gss::Trainer random_run(gss::test::context(), config);
  CHECK(white_run.step().loss != random_run.step().loss);
  fs::remove_all(dir);
}
