// Dataset (COLMAP capture -> views, split, lazy capped image cache) and initialisation from SfM points.
#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <random>
#include <sstream>
#include <string>
#include <string_view>
#include <thread>
#include <utility>
#include <vector>

#include "core/colmap.h"
#include "core/colmap_write.h"
#include "core/image_decode.h"
#include "gsscale/dataset.h"
#include "gsscale/errors.h"
#include "gsscale/image.h"
#include "gsscale/log.h"
#include "support/test_data.h"
#include "train/init.h"

namespace fs = std::filesystem;
using Catch::Matchers::Contains;

namespace {

// A writable copy of a capture (../shared is read-only): images/ and the model folder.
fs::path copy_capture(const std::string& src, const std::string& name) {
  const fs::path dst = gss::test::scratch_dir("gss_test_train_" + name);
  fs::copy(fs::path(src) / "images", dst / "images", fs::copy_options::recursive);
  fs::copy(fs::path(src) / "sparse", dst / "sparse", fs::copy_options::recursive);
  return dst;
}

// Captures std::cerr for the lifetime of the object.
// The library's log messages (gsscale/log.h) while it lives; the default sink (stderr) again after.
struct LogCapture {
  std::vector<std::pair<gss::LogLevel, std::string>> messages;
  LogCapture() {
    gss::set_log_sink(
        [this](gss::LogLevel level, std::string_view m) { messages.emplace_back(level, std::string(m)); });
  }
  ~LogCapture() { gss::set_log_sink({}); }
};

// A one-image capture with a PINHOLE camera of w x h, image file `name` written from `img`.
fs::path tiny_capture(const std::string& tag, const std::string& name, const gss::Image& img) {
  const fs::path dir = gss::test::scratch_dir("gss_test_train_" + tag);
  gss::ColmapModel m;
  gss::ColmapCamera cam;
  cam.id = 1;
  cam.model = "PINHOLE";
  cam.model_id = 1;
  cam.width = img.width;
  cam.height = img.height;
  cam.params = {10.0, 10.0, img.width / 2.0, img.height / 2.0};
  m.cameras[1] = cam;
  gss::ColmapImage im;
  im.id = 1;
  im.camera_id = 1;
  im.name = name;
  im.tvec[2] = 5.0;
  m.images.push_back(im);
  gss::ColmapPoint p;
  p.id = 1;
  p.rgb[0] = 200;
  m.points.push_back(p);
  fs::create_directories(dir / "sparse" / "0");
  gss::write_colmap_binary(m, (dir / "sparse" / "0").string());
  fs::create_directories(dir / "images");
  gss::write_image((dir / "images" / name).string(), img);
  return dir;
}

double mean_of(const gss::Image& img) {
  double s = 0;
  for (float v : img.pixels) s += v;
  return s / static_cast<double>(img.pixels.size());
}

gss::Camera camera_at(const std::array<double, 3>& centre, double yaw) {
  // R = rotation about y by yaw; t = -R C so the centre is C.
  const double c = std::cos(yaw), s = std::sin(yaw);
  const double R[9] = {c, 0, s, 0, 1, 0, -s, 0, c};
  gss::Camera cam;
  for (int r = 0; r < 3; ++r) {
    double t = 0;
    for (int k = 0; k < 3; ++k) {
      cam.viewmat[r * 4 + k] = static_cast<float>(R[r * 3 + k]);
      t -= R[r * 3 + k] * centre[k];
    }
    cam.viewmat[r * 4 + 3] = static_cast<float>(t);
  }
  cam.viewmat[15] = 1.0f;
  return cam;
}

}  // namespace

TEST_CASE("dataset: statuette opens with 23 views and the every-8th test split", "[train]") {
  GSS_REQUIRE_SHARED(dir, "colmap/statuette");
  const gss::Dataset ds = gss::Dataset::open(dir);
  REQUIRE(ds.size() == 23);
  REQUIRE(ds.test_views() == std::vector<size_t>{0, 8, 16});
  CHECK(ds.train_views().size() == 20);
  CHECK(ds.view(0).name == "DSC_5283.jpg");
  CHECK(ds.view(8).name == "DSC_5291.jpg");
  CHECK(ds.view(16).name == "DSC_5299.jpg");
  CHECK(ds.view(0).test);
  CHECK_FALSE(ds.view(1).test);
  for (size_t i = 1; i < ds.size(); ++i) CHECK(ds.view(i - 1).name < ds.view(i).name);
  CHECK(ds.points().size() == 1443);
  CHECK(ds.unregistered_count() == 0);

  gss::DatasetOptions no_split;
  no_split.test_every = 0;
  const gss::Dataset all = gss::Dataset::open(dir, no_split);
  CHECK(all.test_views().empty());
  CHECK(all.train_views().size() == 23);
}

TEST_CASE("dataset: a view and point subset (a scale-out cell) keeps the roles of the whole capture's split",
          "[train]") {
  GSS_REQUIRE_SHARED(dir, "colmap/statuette");
  const gss::Dataset whole = gss::Dataset::open(dir);
  gss::DatasetOptions cell;
  // Out of order and repeated on purpose: the views keep the capture's name order.
  cell.view_subset = {whole.view(9).name, whole.view(8).name, whole.view(1).name, whole.view(9).name};
  cell.point_subset = {7, 3, 1000};
  const gss::Dataset part = gss::Dataset::open(dir, cell);
  REQUIRE(part.size() == 3);
  CHECK(part.view(0).name == whole.view(1).name);
  CHECK(part.view(1).name == whole.view(8).name);
  CHECK(part.view(2).name == whole.view(9).name);
  CHECK(part.test_views() == std::vector<size_t>{1});  // view 8 is held out in the whole capture
  CHECK(part.train_views() == std::vector<size_t>{0, 2});
  CHECK(part.image(2).pixels == whole.image(9).pixels);
  REQUIRE(part.points().size() == 3);
  CHECK(part.points().xyz[0] == whole.points().xyz[7]);
  CHECK(part.points().xyz[1] == whole.points().xyz[3]);
  CHECK(part.points().rgb[2] == whole.points().rgb[1000]);

  gss::DatasetOptions unknown;
  unknown.view_subset = {whole.view(2).name, "no_such.jpg"};
  CHECK_THROWS_WITH(gss::Dataset::open(dir, unknown), Contains("view_subset names 'no_such.jpg'"));
  gss::DatasetOptions far;
  far.point_subset = {1443};
  CHECK_THROWS_WITH(gss::Dataset::open(dir, far), Contains("point_subset holds index 1443 but the capture has 1443"));
}

TEST_CASE("dataset: decode_images = false opens the same capture without decoding a pixel", "[train]") {
  GSS_REQUIRE_SHARED(dir, "colmap/statuette");
  const gss::Dataset decoded = gss::Dataset::open(dir);
  CHECK(decoded.cache_bytes_used() > 0);
  gss::DatasetOptions plan;
  plan.decode_images = false;
  const gss::Dataset lazy = gss::Dataset::open(dir, plan);
  CHECK(lazy.cache_bytes_used() == 0);
  REQUIRE(lazy.size() == decoded.size());
  for (size_t i = 0; i < lazy.size(); ++i) {
    CHECK(lazy.view(i).name == decoded.view(i).name);
    CHECK(lazy.view(i).camera.fx == decoded.view(i).camera.fx);
    CHECK(lazy.view(i).camera.width == decoded.view(i).camera.width);
  }
  CHECK(lazy.test_views() == decoded.test_views());
  CHECK(lazy.points().xyz == decoded.points().xyz);
  CHECK(lazy.image(5).pixels == decoded.image(5).pixels);  // decoded on first use
  CHECK(lazy.cache_bytes_used() > 0);
}

TEST_CASE("dataset: images load at their camera's size as RGB in 0..1", "[train]") {
  GSS_REQUIRE_SHARED(dir, "colmap/statuette");
  const gss::Dataset ds = gss::Dataset::open(dir);
  for (size_t i : {size_t(0), size_t(11), size_t(22)}) {
    const gss::Image img = ds.image(i);
    CHECK(img.width == ds.view(i).camera.width);
    CHECK(img.height == ds.view(i).camera.height);
    REQUIRE(img.channels == 3);
    REQUIRE(img.pixels.size() == size_t(img.width) * img.height * 3);
    float lo = 1, hi = 0;
    for (float v : img.pixels) {
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
    CHECK(lo >= 0.0f);
    CHECK(hi <= 1.0f);
    CHECK(hi > lo);
  }
}

TEST_CASE("dataset: downscale 2 writes images_2 once and halves the cameras", "[train]") {
  GSS_REQUIRE_SHARED(src, "colmap/statuette");
  const fs::path dir = copy_capture(src, "downscale");
  const gss::Dataset full = gss::Dataset::open(dir.string());
  gss::DatasetOptions opt;
  opt.downscale = 2;
  const gss::Dataset half = gss::Dataset::open(dir.string(), opt);
  REQUIRE(half.size() == 23);
  CHECK(half.downscale_cache_dir() == (dir / "images_2").string());
  for (size_t i = 0; i < half.size(); ++i) {
    const gss::Camera& a = full.view(i).camera;
    const gss::Camera& b = half.view(i).camera;
    CHECK(b.fx == Approx(a.fx / 2));
    CHECK(b.fy == Approx(a.fy / 2));
    CHECK(b.cx == Approx(a.cx / 2));
    CHECK(b.cy == Approx(a.cy / 2));
    CHECK(b.width == (a.width + 1) / 2);
    CHECK(b.height == (a.height + 1) / 2);
    CHECK(b.viewmat == a.viewmat);
  }
  const gss::Image small = half.image(3);
  CHECK(small.width == half.view(3).camera.width);
  CHECK(small.height == half.view(3).camera.height);
  const fs::path written = dir / "images_2" / half.view(3).name;
  REQUIRE(fs::is_regular_file(written));
  // Area averaging keeps the mean brightness (JPEG re-encoding costs a little).
  CHECK(mean_of(small) == Approx(mean_of(full.image(3))).margin(0.01));

  // A second open finds the reduced file and uses it instead of resizing again.
  const auto stamp = fs::last_write_time(written);
  const gss::Dataset again = gss::Dataset::open(dir.string(), opt);
  CHECK(again.view(3).image_path == written.string());
  CHECK(again.view(3).camera.width == half.view(3).camera.width);
  (void)again.image(3);
  CHECK(fs::last_write_time(written) == stamp);
}

TEST_CASE("dataset: reduced images go to XDG_CACHE_HOME when images_N cannot be made", "[train]") {
  GSS_REQUIRE_SHARED(src, "colmap/book/undistorted");
  const fs::path dir = copy_capture(src, "xdg");
  { std::ofstream(dir / "images_2") << "a file where the folder would go"; }
  const fs::path cache = gss::test::scratch_dir("gss_test_train_xdg_cache");
  const char* old = std::getenv("XDG_CACHE_HOME");
  const std::string saved = old ? old : "";
  ::setenv("XDG_CACHE_HOME", cache.string().c_str(), 1);
  gss::DatasetOptions opt;
  opt.downscale = 2;
  std::string cache_dir;
  gss::Image img;
  try {
    const gss::Dataset ds = gss::Dataset::open(dir.string(), opt);
    cache_dir = ds.downscale_cache_dir();
    img = ds.image(0);
    CHECK(fs::is_regular_file(ds.view(0).image_path));
    CHECK(img.width == ds.view(0).camera.width);
  } catch (...) {
    old ? ::setenv("XDG_CACHE_HOME", saved.c_str(), 1) : ::unsetenv("XDG_CACHE_HOME");
    throw;
  }
  old ? ::setenv("XDG_CACHE_HOME", saved.c_str(), 1) : ::unsetenv("XDG_CACHE_HOME");
  CHECK_THAT(cache_dir, Contains((cache / "gsscale" / "images").string()));
}

TEST_CASE("dataset: images missing on disk give one error listing them", "[train]") {
  GSS_REQUIRE_SHARED(src, "colmap/statuette");
  const fs::path dir = copy_capture(src, "missing");
  fs::remove(dir / "images" / "DSC_5290.jpg");
  fs::remove(dir / "images" / "DSC_5301.jpg");
  try {
    (void)gss::Dataset::open(dir.string());
    FAIL("expected an InputError");
  } catch (const gss::InputError& e) {
    const std::string msg = e.what();
    CHECK_THAT(msg, Contains("2 of 23"));
    CHECK_THAT(msg, Contains("DSC_5290.jpg"));
    CHECK_THAT(msg, Contains("DSC_5301.jpg"));
    CHECK_THAT(msg, Contains((dir / "images").string()));
  }
}

TEST_CASE("dataset: images the model lacks are ignored with one warning to the log sink", "[train]") {
  GSS_REQUIRE_SHARED(src, "colmap/statuette");
  const fs::path dir = copy_capture(src, "extra");
  fs::copy_file(dir / "images" / "DSC_5283.jpg", dir / "images" / "unregistered_0001.jpg");
  fs::copy_file(dir / "images" / "DSC_5284.jpg", dir / "images" / "unregistered_0002.jpg");
  LogCapture log;
  const gss::Dataset ds = gss::Dataset::open(dir.string());
  CHECK(ds.size() == 23);
  CHECK(ds.unregistered_count() == 2);
  REQUIRE(log.messages.size() == 1);
  CHECK(log.messages[0].first == gss::LogLevel::warning);
  CHECK_THAT(log.messages[0].second, Contains("2 image(s)") && Contains("not in the COLMAP model"));
  CHECK(log.messages[0].second.find('\n') == std::string::npos);
}

TEST_CASE("dataset: an image whose size disagrees with its camera is an error naming both sizes", "[train]") {
  GSS_REQUIRE_SHARED(src, "colmap/statuette");
  const fs::path dir = copy_capture(src, "badsize");
  gss::Image wrong;
  wrong.width = 40;
  wrong.height = 30;
  wrong.channels = 3;
  wrong.pixels.assign(40 * 30 * 3, 0.5f);
  gss::write_image((dir / "images" / "DSC_5295.jpg").string(), wrong);
  try {
    (void)gss::Dataset::open(dir.string());
    FAIL("expected an InputError");
  } catch (const gss::InputError& e) {
    const std::string msg = e.what();
    CHECK_THAT(msg, Contains("DSC_5295.jpg"));
    CHECK_THAT(msg, Contains("40x30"));
    CHECK_THAT(msg, Contains("1000x"));
  }
}

TEST_CASE("dataset: the book's distorted model is refused clearly, its undistorted copy opens", "[train]") {
  GSS_REQUIRE_SHARED(book, "colmap/book");
  try {
    (void)gss::Dataset::open(book);
    FAIL("expected an InputError");
  } catch (const gss::InputError& e) {
    CHECK_THAT(std::string(e.what()), Contains("SIMPLE_RADIAL"));
    CHECK_THAT(std::string(e.what()), Contains("image_undistorter"));
  }
  const gss::Dataset ds = gss::Dataset::open(book + "/undistorted");
  REQUIRE(ds.size() == 7);
  CHECK(ds.test_views() == std::vector<size_t>{0});
  CHECK(ds.points().size() == 699);
  const gss::Image img = ds.image(6);
  CHECK(img.width == ds.view(6).camera.width);
  CHECK(img.height == ds.view(6).camera.height);
}

TEST_CASE("dataset: the LRU cache stays under its cap and is safe across threads", "[train]") {
  GSS_REQUIRE_SHARED(dir, "colmap/statuette");
  gss::DatasetOptions opt;
  const size_t one = size_t(1000) * 662 * 3 * sizeof(float);  // largest statuette image
  opt.cache_bytes = 2 * one + one / 2;                        // room for two images
  const gss::Dataset ds = gss::Dataset::open(dir, opt);
  std::vector<std::shared_ptr<const gss::Image>> held;
  for (size_t i = 0; i < 6; ++i) {
    held.push_back(ds.image_shared(i));
    CHECK(ds.cache_bytes_used() <= opt.cache_bytes);
    CHECK(ds.cache_bytes_used() > 0);
  }
  CHECK(ds.image_shared(5) == held[5]);  // most recent: a hit
  CHECK(ds.image_shared(0) != held[0]);  // oldest: evicted and decoded again
  CHECK(ds.cache_bytes_used() <= opt.cache_bytes);

  std::vector<std::thread> threads;
  for (int t = 0; t < 2; ++t) {
    threads.emplace_back([&ds, t] {
      for (size_t k = 0; k < 6; ++k) (void)ds.image_shared((k * 3 + t) % 8);
    });
  }
  for (auto& th : threads) th.join();
  CHECK(ds.cache_bytes_used() <= opt.cache_bytes);

  gss::DatasetOptions tiny = opt;
  tiny.cache_bytes = 1024;  // smaller than one image: nothing is kept, loading still works
  const gss::Dataset none = gss::Dataset::open(dir, tiny);
  CHECK(none.image(2).width == none.view(2).camera.width);
  CHECK(none.cache_bytes_used() == 0);
}

TEST_CASE("dataset: RGBA composites over the background or keeps alpha as a mask", "[train]") {
  gss::Image rgba;  // 2 x 1: half-transparent grey-ish pixel, opaque red pixel
  rgba.width = 2;
  rgba.height = 1;
  rgba.channels = 4;
  // write_image treats colour as premultiplied (OIIO's convention), so 0.4 at alpha 0.5 is stored as 0.8.
  rgba.pixels = {0.4f, 0.4f, 0.4f, 0.5f, 1.0f, 0.0f, 0.0f, 1.0f};
  const fs::path dir = tiny_capture("rgba", "a.png", rgba);
  gss::DatasetOptions white;
  white.background = {1, 1, 1};
  const gss::Image c = gss::Dataset::open(dir.string(), white).image(0);
  REQUIRE(c.channels == 3);
  CHECK(c.pixels[0] == Approx(0.4 + 0.5).margin(1.0 / 255));
  CHECK(c.pixels[3] == Approx(1.0).margin(1e-6));
  CHECK(c.pixels[4] == Approx(0.0).margin(1e-6));

  gss::DatasetOptions mask;
  mask.alpha = "mask";
  const gss::Image m = gss::Dataset::open(dir.string(), mask).image(0);
  REQUIRE(m.channels == 4);
  CHECK(m.pixels[0] == Approx(0.8).margin(1.0 / 255));  // straight colour
  CHECK(m.pixels[3] == Approx(0.5).margin(1.0 / 255));
  CHECK(m.pixels[7] == Approx(1.0));

  gss::DatasetOptions bad;
  bad.alpha = "premultiply";
  CHECK_THROWS_AS(gss::Dataset::open(dir.string(), bad), gss::InputError);
}

TEST_CASE("dataset: resize_area is an exact box filter and handles fractional footprints", "[train]") {
  gss::Image src;
  src.width = 4;
  src.height = 2;
  src.channels = 1;
  src.pixels = {0, 1, 2, 3, 4, 5, 6, 7};
  const gss::Image half = gss::resize_area(src, 2, 1);
  REQUIRE(half.pixels.size() == 2);
  CHECK(half.pixels[0] == Approx((0 + 1 + 4 + 5) / 4.0));
  CHECK(half.pixels[1] == Approx((2 + 3 + 6 + 7) / 4.0));
  gss::Image row;
  row.width = 3;
  row.height = 1;
  row.channels = 1;
  row.pixels = {0, 3, 6};
  const gss::Image two = gss::resize_area(row, 2, 1);  // footprints [0, 1.5) and [1.5, 3)
  CHECK(two.pixels[0] == Approx((0 + 0.5 * 3) / 1.5));
  CHECK(two.pixels[1] == Approx((0.5 * 3 + 6) / 1.5));
}

TEST_CASE("init: grid points get log(spacing) scales, identity rotations and SH DC colours", "[train]") {
  std::vector<std::array<float, 3>> xyz;
  std::vector<std::array<uint8_t, 3>> rgb;
  const float spacing = 2.0f;
  for (int z = 0; z < 5; ++z)
    for (int y = 0; y < 5; ++y)
      for (int x = 0; x < 5; ++x) {
        xyz.push_back({x * spacing, y * spacing, z * spacing});
        rgb.push_back({255, 0, static_cast<uint8_t>(x * 50)});
      }
  const gss::GaussianSet g = gss::init_from_points(xyz, rgb, 3);
  REQUIRE(g.size() == 125);
  REQUIRE(g.sh_coeffs.size() == 125 * 16 * 3);
  const float c0 = 0.28209479177387814f;
  for (size_t i = 0; i < g.size(); ++i) {
    // Every grid point, corners included, has at least 3 neighbours at exactly the spacing.
    for (int a = 0; a < 3; ++a) CHECK(g.log_scales[i * 3 + a] == Approx(std::log(spacing)));
    CHECK(g.quats[i * 4] == 1.0f);
    CHECK(g.quats[i * 4 + 1] == 0.0f);
    CHECK(g.opacity_logits[i] == Approx(std::log(0.1f / 0.9f)));
    CHECK(g.sh_coeffs[i * 48 + 0] == Approx((1.0f - 0.5f) / c0));
    CHECK(g.sh_coeffs[i * 48 + 1] == Approx(-0.5f / c0));
    CHECK(g.sh_coeffs[i * 48 + 2] == Approx((rgb[i][2] / 255.0f - 0.5f) / c0));
    for (int k = 3; k < 48; ++k) CHECK(g.sh_coeffs[i * 48 + k] == 0.0f);
    CHECK(g.means[i * 3 + 1] == xyz[i][1]);
  }
}

TEST_CASE("init: neighbour distances match brute force, duplicates clamp, small clouds work", "[train]") {
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-3.0f, 3.0f);
  std::vector<std::array<float, 3>> xyz(1500);
  for (auto& p : xyz) p = {u(rng), u(rng) * 0.1f, u(rng)};  // flattened, like SfM points on a surface
  const std::vector<float> d = gss::neighbour_distances(xyz);
  for (size_t i = 0; i < xyz.size(); i += 7) {
    std::vector<double> d2;
    for (size_t j = 0; j < xyz.size(); ++j) {
      if (j == i) continue;
      double s = 0;
      for (int a = 0; a < 3; ++a) s += double(xyz[i][a] - xyz[j][a]) * (xyz[i][a] - xyz[j][a]);
      d2.push_back(s);
    }
    std::partial_sort(d2.begin(), d2.begin() + 3, d2.end());
    CHECK(d[i] == Approx(std::sqrt((d2[0] + d2[1] + d2[2]) / 3)).epsilon(1e-5));
  }

  // On a line 0, 1, 3, 6 the first point's neighbours are 1, 3, 6 away: RMS sqrt(46 / 3).
  const std::vector<float> line = gss::neighbour_distances({{0, 0, 0}, {1, 0, 0}, {3, 0, 0}, {6, 0, 0}});
  CHECK(line[0] == Approx(std::sqrt(46.0 / 3)));

  const std::vector<std::array<float, 3>> dup(5, {1, 2, 3});
  const gss::GaussianSet g = gss::init_from_points(dup, std::vector<std::array<uint8_t, 3>>(5), 0);
  for (float ls : g.log_scales) CHECK(ls == Approx(std::log(1e-7f)));
  CHECK(g.sh_coeffs.size() == 5 * 3);

  const std::vector<float> two = gss::neighbour_distances({{0, 0, 0}, {0, 4, 0}});
  CHECK(two[0] == Approx(4.0f));
  CHECK(gss::neighbour_distances({{1, 1, 1}})[0] == 1.0f);

  CHECK_THROWS_AS(gss::init_from_points({}, {}, 3), gss::InputError);
  CHECK_THROWS_AS(gss::init_from_points({{0, 0, 0}}, {}, 3), gss::InputError);
  CHECK_THROWS_AS(gss::init_from_points({{NAN, 0, 0}}, {{0, 0, 0}}, 3), gss::InputError);
}

TEST_CASE("init: scene_scale is 1.1 x the largest camera distance from the mean centre", "[train]") {
  std::vector<gss::Camera> cams = {camera_at({3, 1, 0}, 0.3), camera_at({-1, 1, 0}, -1.0),
                                   camera_at({1, 1, 2}, 2.0), camera_at({1, 1, -2}, 0.0)};
  // Centres average to (1, 1, 0); each is 2 away.
  const auto c = gss::camera_centre(cams[0]);
  CHECK(c[0] == Approx(3.0f));
  CHECK(c[1] == Approx(1.0f));
  CHECK(gss::scene_scale(cams) == Approx(2.2f));
  cams.push_back(camera_at({1, 5, 0}, 1.0));  // now the mean moves to (1, 1.8, 0): farthest 3.2 away
  CHECK(gss::scene_scale(cams) == Approx(1.1 * 3.2));
  CHECK_THROWS_AS(gss::scene_scale({}), gss::InputError);

  GSS_REQUIRE_SHARED(dir, "colmap/statuette");
  const float s = gss::scene_scale(gss::Dataset::open(dir).cameras());
  CHECK(std::isfinite(s));
  CHECK(s > 0.0f);
}

TEST_CASE("init: random_points_in_bounds is deterministic and inside the box", "[train]") {
  const auto a = gss::random_points_in_bounds(1000, {-1, 0, 2}, {1, 0.5f, 3}, 42);
  const auto b = gss::random_points_in_bounds(1000, {-1, 0, 2}, {1, 0.5f, 3}, 42);
  CHECK(a == b);
  for (const auto& p : a) {
    CHECK(p[0] >= -1.0f);
    CHECK(p[0] <= 1.0f);
    CHECK(p[1] >= 0.0f);
    CHECK(p[1] <= 0.5f);
    CHECK(p[2] >= 2.0f);
    CHECK(p[2] <= 3.0f);
  }
  CHECK(gss::random_points_in_bounds(10, {0, 0, 0}, {1, 1, 1}, 43) != gss::random_points_in_bounds(10, {0, 0, 0}, {1, 1, 1}, 42));
}

TEST_CASE("dataset: undistorting the book's SIMPLE_RADIAL frames matches COLMAP's undistorted copy", "[train]") {
  GSS_REQUIRE_SHARED(book, "colmap/book");
  gss::DatasetOptions opt;
  opt.undistort = true;
  const gss::Dataset ours = gss::Dataset::open(book, opt);
  const gss::Dataset colmap = gss::Dataset::open(book + "/undistorted");
  REQUIRE(ours.size() == colmap.size());
  for (size_t i = 0; i < ours.size(); ++i) {
    REQUIRE(ours.view(i).name == colmap.view(i).name);
    const gss::Camera& a = ours.view(i).camera;
    const gss::Camera& b = colmap.view(i).camera;
    CHECK(a.width == b.width);
    CHECK(a.height == b.height);
    CHECK(a.fx == Approx(b.fx));
    CHECK(a.cx == Approx(b.cx));
    CHECK(a.cy == Approx(b.cy));
    for (int k = 0; k < 16; ++k) CHECK(a.viewmat[k] == Approx(b.viewmat[k]).margin(1e-6));
  }
  // Pixels: COLMAP's JPEGs against ours from the distorted JPEGs; the error is JPEG noise, while
  // skipping the undistortion (a plain resize to the same size) is visibly worse.
  for (size_t i : {size_t(0), size_t(4)}) {
    const gss::Image a = ours.image(i);
    const gss::Image b = colmap.image(i);
    REQUIRE(a.pixels.size() == b.pixels.size());
    const gss::Image naive = gss::resize_area(gss::read_image(book + "/images/" + ours.view(i).name), a.width, a.height);
    double err = 0, naive_err = 0;
    for (size_t k = 0; k < a.pixels.size(); ++k) {
      err += std::abs(a.pixels[k] - b.pixels[k]);
      naive_err += std::abs(naive.pixels[k] - b.pixels[k]);
    }
    err /= a.pixels.size();
    naive_err /= a.pixels.size();
    INFO("view " << i << ": mean abs error " << err << ", without undistortion " << naive_err);
    CHECK(err < 0.01);
    CHECK(naive_err > 2 * err);
  }
  gss::DatasetOptions half = opt;
  half.downscale = 2;
  const gss::Dataset small = gss::Dataset::open(book, half);
  CHECK(small.view(0).camera.fx == Approx(ours.view(0).camera.fx / 2));
  CHECK(small.image(0).width == small.view(0).camera.width);
}
