// Blender / NeRF-synthetic and nerfstudio captures as datasets: tiny captures written by the tests
// (cameras checked against hand computations, the split, white compositing, downscale and its cache,
// distortion refused or undistorted like COLMAP's OPENCV, initial points, bad files), and the real lego
// scene when ../shared/data has it.
#include <array>
#include <catch2/catch.hpp>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <sstream>
#include <string>
#include <vector>

#include "core/colmap.h"
#include "core/colmap_write.h"
#include "core/composite.h"
#include "core/image_decode.h"
#include "core/lens.h"
#include "gsscale/dataset.h"
#include "gsscale/errors.h"
#include "gsscale/image.h"
#include "support/input_error.h"
#include "support/scoped_env.h"
#include "support/test_data.h"
#include "train/init.h"

namespace fs = std::filesystem;
using Catch::Matchers::Contains;

namespace {

using gss::test::require_input_error;

constexpr int kSize = 16;  // the tiny captures' images are 16x16
// camera_angle_x giving fx = 16 at 16 pixels: 2 atan(0.5 * 16 / 16).
const double kAngle = 2 * std::atan(0.5);

using Mat4 = std::array<double, 16>;

// The OpenGL camera-to-world matrix of a Blender camera at `eye` looking at the origin, +Z up.
Mat4 looking_at_origin(const std::array<double, 3>& eye) {
  auto norm = [](std::array<double, 3> v) {
    const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    return std::array<double, 3>{v[0] / n, v[1] / n, v[2] / n};
  };
  auto cross = [](const std::array<double, 3>& a, const std::array<double, 3>& b) {
    return std::array<double, 3>{a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
  };
  const auto fwd = norm({-eye[0], -eye[1], -eye[2]});
  const auto right = norm(cross(fwd, {0, 0, 1}));
  const auto up = cross(right, fwd);
  return {right[0], up[0], -fwd[0], eye[0], right[1], up[1], -fwd[1], eye[1],
          right[2], up[2], -fwd[2], eye[2], 0,        0,     0,       1};
}

std::string json_matrix(const Mat4& m) {
  std::ostringstream s;
  s.precision(17);
  s << "[";
  for (int r = 0; r < 4; ++r) {
    s << (r ? ",[" : "[");
    for (int c = 0; c < 4; ++c) s << (c ? "," : "") << m[size_t(r * 4 + c)];
    s << "]";
  }
  s << "]";
  return s.str();
}

// A w x h RGBA image: transparent in the left half, opaque (r, g, b) in the right half.
gss::Image half_transparent(int w, int h, float r, float g, float b) {
  gss::Image img;
  img.width = w;
  img.height = h;
  img.channels = 4;
  img.pixels.assign(size_t(w) * h * 4, 0.0f);
  for (int y = 0; y < h; ++y)
    for (int x = w / 2; x < w; ++x) {
      float* p = &img.pixels[(size_t(y) * w + x) * 4];
      p[0] = r, p[1] = g, p[2] = b, p[3] = 1.0f;
    }
  return img;
}

void write_text(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << text;
}

struct BlenderFrame {
  std::string file_path;  // as written in the JSON
  std::array<double, 3> eye;
};

// A Blender capture: train frames r_0..r_2, test frames r_0, r_1, cameras around the origin.
const std::vector<BlenderFrame> kTrain = {{"./train/r_0", {0, -4, 0}}, {"./train/r_1", {4, 0, 1}}, {"./train/r_2", {-3, 2, 2}}};
const std::vector<BlenderFrame> kTest = {{"./test/r_0", {0, 4, 0.5}}, {"./test/r_1", {2, -3, 3}}};

std::string blender_json(const std::vector<BlenderFrame>& frames, double angle = kAngle) {
  std::ostringstream s;
  s.precision(17);
  s << "{\"camera_angle_x\": " << angle << ", \"frames\": [";
  for (size_t i = 0; i < frames.size(); ++i)
    s << (i ? "," : "") << "{\"file_path\": \"" << frames[i].file_path
      << "\", \"rotation\": 0.0, \"transform_matrix\": " << json_matrix(looking_at_origin(frames[i].eye)) << "}";
  s << "]}";
  return s.str();
}

fs::path blender_capture(const std::string& tag) {
  const fs::path dir = gss::test::scratch_dir("gss_test_blender_" + tag);
  write_text(dir / "transforms_train.json", blender_json(kTrain));
  write_text(dir / "transforms_test.json", blender_json(kTest));
  write_text(dir / "transforms_val.json", "not even JSON: ignored");
  for (const auto* list : {&kTrain, &kTest}) {
    for (const BlenderFrame& f : *list) {
      const fs::path p = dir / (f.file_path + ".png");
      fs::create_directories(p.parent_path());
      gss::write_image(p.string(), half_transparent(kSize, kSize, 1, 0, 0));
    }
  }
  return dir;
}

std::array<double, 2> project(const gss::Camera& c, const std::array<double, 3>& p, double* depth = nullptr) {
  const auto& m = c.viewmat;
  double q[3];
  for (int r = 0; r < 3; ++r) q[r] = m[r * 4] * p[0] + m[r * 4 + 1] * p[1] + m[r * 4 + 2] * p[2] + m[r * 4 + 3];
  if (depth) *depth = q[2];
  return {c.fx * q[0] / q[2] + c.cx, c.fy * q[1] / q[2] + c.cy};
}

size_t view_named(const gss::Dataset& ds, const std::string& name) {
  for (size_t i = 0; i < ds.size(); ++i)
    if (ds.view(i).name == name) return i;
  FAIL("no view named " << name);
  return 0;
}

using gss::test::ScopedEnv;

}  // namespace

TEST_CASE("blender capture: intrinsics, the axis conversion, the files' split and white compositing", "[train]") {
  const fs::path dir = blender_capture("basic");
  CHECK(gss::detect_capture_format(dir.string()) == gss::CaptureFormat::blender);
  gss::DatasetOptions opt;
  opt.background = {1, 1, 1};
  opt.test_every = 2;  // does not apply: the files are the split
  const gss::Dataset ds = gss::Dataset::open(dir.string(), opt);
  CHECK(ds.format() == gss::CaptureFormat::blender);
  REQUIRE(ds.size() == 5);
  CHECK(ds.view(0).name == "test/r_0.png");
  CHECK(ds.view(4).name == "train/r_2.png");
  CHECK(ds.test_views() == std::vector<size_t>{0, 1});
  CHECK(ds.train_views() == std::vector<size_t>{2, 3, 4});
  CHECK(ds.points().size() == 0);

  const gss::Camera& cam = ds.view(view_named(ds, "train/r_0.png")).camera;
  CHECK(cam.width == kSize);
  CHECK(cam.height == kSize);
  CHECK(cam.fx == Approx(16.0));  // 0.5 * 16 / tan(0.5 * camera_angle_x)
  CHECK(cam.fy == Approx(16.0));
  CHECK(cam.cx == 8.0f);
  CHECK(cam.cy == 8.0f);
  // By hand: the camera at (0, -4, 0) looks along +Y with +Z up. The point (1, 0, 0.5) is 4 ahead, 1 to
  // the right and 0.5 up: pixel (8 + 16 * 1/4, 8 - 16 * 0.5/4) = (12, 6).
  double depth = 0;
  const auto px = project(cam, {1, 0, 0.5}, &depth);
  CHECK(depth == Approx(4.0));
  CHECK(px[0] == Approx(12.0));
  CHECK(px[1] == Approx(6.0));
  // Every camera looks at the origin: it lands on the image centre, in front, at the camera's distance.
  const std::vector<BlenderFrame> all = {kTest[0], kTest[1], kTrain[0], kTrain[1], kTrain[2]};  // sorted by name
  for (size_t i = 0; i < ds.size(); ++i) {
    const auto o = project(ds.view(i).camera, {0, 0, 0}, &depth);
    const auto& e = all[i].eye;
    CHECK(depth == Approx(std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2])));
    CHECK(o[0] == Approx(8.0).margin(1e-4));
    CHECK(o[1] == Approx(8.0).margin(1e-4));
    const auto c = gss::camera_centre(ds.view(i).camera);
    for (int a = 0; a < 3; ++a) CHECK(c[size_t(a)] == Approx(e[size_t(a)]).margin(1e-5));
  }
  // Transparent pixels take the background, opaque ones keep their colour.
  const gss::Image img = ds.image(0);
  REQUIRE(img.channels == 3);
  CHECK(img.pixels[0] == 1.0f);
  CHECK(img.pixels[1] == 1.0f);
  CHECK(img.pixels[2] == 1.0f);
  const float* right = &img.pixels[size_t(kSize - 1) * 3];
  CHECK(right[0] == 1.0f);
  CHECK(right[1] == 0.0f);
  CHECK(right[2] == 0.0f);
  CHECK(gss::Dataset::open(dir.string()).image(0).pixels[0] == 0.0f);  // the default background is black
}

TEST_CASE("blender capture: kept alpha composited later gives the bits of compositing on load", "[train]") {
  const fs::path dir = blender_capture("alpha");
  // Partial alpha everywhere: a ramp over x, colours over y.
  gss::Image img;
  img.width = img.height = kSize;
  img.channels = 4;
  for (int y = 0; y < kSize; ++y)
    for (int x = 0; x < kSize; ++x)
      for (const float v : {float(y) / kSize, 0.3f, 1.0f - float(y) / kSize, float(x) / (kSize - 1)})
        img.pixels.push_back(v);
  gss::write_image((dir / "train/r_1.png").string(), img);
  const std::array<float, 3> bg = {0.2f, 0.55f, 0.9f};
  gss::DatasetOptions composite;
  composite.background = bg;
  gss::DatasetOptions mask = composite;
  mask.alpha = "mask";
  const gss::Dataset a = gss::Dataset::open(dir.string(), composite), b = gss::Dataset::open(dir.string(), mask);
  const size_t v = view_named(a, "train/r_1.png");
  const gss::Image kept = b.image(v);
  REQUIRE(kept.channels == 4);
  CHECK(gss::composite_over(kept, bg).pixels == a.image(v).pixels);  // bit for bit
  CHECK(gss::composite_over(a.image(v), bg).pixels == a.image(v).pixels);  // RGB passes through
  fs::remove_all(dir);
}

TEST_CASE("blender capture: downscale writes train_2/ and test_2/, or the user cache when read-only", "[train]") {
  const fs::path dir = blender_capture("downscale");
  gss::DatasetOptions opt;
  opt.downscale = 2;
  {
    const gss::Dataset ds = gss::Dataset::open(dir.string(), opt);
    CHECK(ds.downscale_cache_dir() == dir.string());
    const size_t i = view_named(ds, "train/r_1.png");
    CHECK(ds.view(i).image_path == (dir / "train_2" / "r_1.png").string());
    CHECK(fs::is_regular_file(dir / "test_2" / "r_0.png"));
    CHECK(ds.view(i).camera.width == 8);
    CHECK(ds.view(i).camera.fx == Approx(8.0));
    CHECK(ds.view(i).camera.cx == 4.0f);
    CHECK(ds.image(i).width == 8);
  }
  // A second open finds the copies and makes none.
  const auto stamp = fs::last_write_time(dir / "train_2" / "r_1.png");
  const gss::Dataset again = gss::Dataset::open(dir.string(), opt);
  CHECK(again.view(view_named(again, "train/r_1.png")).image_path == (dir / "train_2" / "r_1.png").string());
  CHECK(fs::last_write_time(dir / "train_2" / "r_1.png") == stamp);

  // A capture whose folder grants no write permission is left alone (even by root, who could write it):
  // the copies go to the user cache under the same sub-folder names.
  const fs::path ro = blender_capture("readonly");
  const fs::path cache = gss::test::scratch_dir("gss_test_blender_xdg");
  const ScopedEnv xdg("XDG_CACHE_HOME", cache.string());
  const fs::perms write = fs::perms::owner_write | fs::perms::group_write | fs::perms::others_write;
  fs::permissions(ro, write, fs::perm_options::remove);
  std::string cache_dir, train_path, test_path;
  try {
    const gss::Dataset ds = gss::Dataset::open(ro.string(), opt);
    cache_dir = ds.downscale_cache_dir();
    train_path = ds.view(view_named(ds, "train/r_0.png")).image_path;
    test_path = ds.view(view_named(ds, "test/r_0.png")).image_path;
    CHECK(ds.image(0).width == 8);
  } catch (...) {
    fs::permissions(ro, write, fs::perm_options::add);
    throw;
  }
  fs::permissions(ro, write, fs::perm_options::add);
  CHECK_THAT(cache_dir, Contains((cache / "gsscale" / "images").string()));
  CHECK(train_path == (fs::path(cache_dir) / "train_2" / "r_0.png").string());
  CHECK(test_path == (fs::path(cache_dir) / "test_2" / "r_0.png").string());
  CHECK(fs::is_regular_file(train_path));
  CHECK_FALSE(fs::exists(ro / "train_2"));
  CHECK_FALSE(fs::exists(ro / "test_2"));
}

TEST_CASE("blender capture: bad files and images are refused naming the file and the field", "[train]") {
  {
    const fs::path dir = blender_capture("other_size");
    gss::write_image((dir / "test" / "r_1.png").string(), half_transparent(12, 16, 0, 1, 0));
    require_input_error([&] { gss::Dataset::open(dir.string()); },
                    {(dir / "test" / "r_1.png").string(), "transforms_test.json frames[1]", "12x16", "16x16"});
  }
  {
    const fs::path dir = blender_capture("missing");
    fs::remove(dir / "train" / "r_2.png");
    require_input_error([&] { gss::Dataset::open(dir.string()); },
                    {"1 of 5 images in transforms_train.json and transforms_test.json are missing", "train/r_2.png"});
  }
  {
    const fs::path dir = blender_capture("no_test");
    fs::remove(dir / "transforms_test.json");
    require_input_error([&] { gss::Dataset::open(dir.string()); }, {(dir / "transforms_test.json").string(), "missing"});
  }
  {
    const fs::path dir = blender_capture("twice");
    write_text(dir / "transforms_test.json", blender_json({kTest[0], {"./train/r_1", {1, 2, 3}}}));
    require_input_error([&] { gss::Dataset::open(dir.string()); }, {"'train/r_1.png' is a frame of", "transforms_test.json frames[1]"});
  }
  {
    const fs::path dir = blender_capture("bad_matrix");
    std::string text = blender_json(kTrain);
    text.replace(text.find("[[", text.find("train/r_1")), 2, "[[7,");
    write_text(dir / "transforms_train.json", text);
    require_input_error([&] { gss::Dataset::open(dir.string()); },
                    {(dir / "transforms_train.json").string() + ": frames[1].transform_matrix: expected 4x4 numbers"});
  }
  {
    const fs::path dir = blender_capture("images_dir");
    gss::DatasetOptions opt;
    opt.images_dir = (dir / "train").string();
    require_input_error([&] { gss::Dataset::open(dir.string(), opt); }, {"images_dir", "COLMAP"});
  }
  const fs::path empty = gss::test::scratch_dir("gss_test_blender_empty");
  require_input_error([&] { gss::detect_capture_format(empty.string()); },
                  {"no capture found", "COLMAP model", "transforms_train.json", "transforms.json"});
  require_input_error([&] { gss::Dataset::open(empty.string()); }, {"no capture found"});
}

namespace {

// A nerfstudio capture: three 16x16 frames in images/ with the file's intrinsics, except b.png, which
// has its own (8x12, fl_x 9). `extra` adds top-level keys.
fs::path nerfstudio_capture(const std::string& tag, const std::string& extra = "", const std::string& b_extra = "") {
  const fs::path dir = gss::test::scratch_dir("gss_test_nerfstudio_" + tag);
  const std::string names[3] = {"a", "b", "c"};
  const std::array<double, 3> eyes[3] = {{0, -4, 0}, {4, 0, 1}, {0, 4, 2}};
  std::ostringstream s;
  s << "{\"fl_x\": 16, \"fl_y\": 17, \"cx\": 7.5, \"cy\": 8.5, \"w\": 16, \"h\": 16" << extra << ", \"frames\": [";
  for (int i = 0; i < 3; ++i) {
    s << (i ? "," : "") << "{\"file_path\": \"./images/" << names[i] << ".png\", \"transform_matrix\": "
      << json_matrix(looking_at_origin(eyes[i]));
    if (i == 1) s << ", \"w\": 8, \"h\": 12, \"fl_x\": 9, \"cx\": 4" << b_extra;
    s << "}";
    fs::create_directories(dir / "images");
    gss::write_image((dir / "images" / (names[i] + ".png")).string(),
                     i == 1 ? half_transparent(8, 12, 0, 0, 1) : half_transparent(kSize, kSize, 0, 1, 0));
  }
  s << "]}";
  write_text(dir / "transforms.json", s.str());
  return dir;
}

}  // namespace

TEST_CASE("nerfstudio capture: the file's and a frame's own intrinsics, the split, sizes against w and h", "[train]") {
  const fs::path dir = nerfstudio_capture("basic");
  CHECK(gss::detect_capture_format(dir.string()) == gss::CaptureFormat::nerfstudio);
  gss::DatasetOptions opt;
  opt.test_every = 2;
  const gss::Dataset ds = gss::Dataset::open(dir.string(), opt);
  CHECK(ds.format() == gss::CaptureFormat::nerfstudio);
  REQUIRE(ds.size() == 3);
  CHECK(ds.view(1).name == "images/b.png");
  CHECK(ds.test_views() == std::vector<size_t>{0, 2});  // every 2nd by name without the file's lists
  const gss::Camera& a = ds.view(0).camera;
  CHECK(a.fx == 16.0f);
  CHECK(a.fy == 17.0f);
  CHECK(a.cx == 7.5f);
  CHECK(a.cy == 8.5f);
  CHECK(a.width == 16);
  const gss::Camera& b = ds.view(1).camera;
  CHECK(b.fx == 9.0f);
  CHECK(b.fy == 17.0f);
  CHECK(b.cx == 4.0f);
  CHECK(b.width == 8);
  CHECK(b.height == 12);
  CHECK(ds.image(1).width == 8);
  // The axes as for Blender: (1, 0, 0.5) seen from (0, -4, 0) is 1 right, 0.5 up, 4 ahead.
  double depth = 0;
  const auto px = project(a, {1, 0, 0.5}, &depth);
  CHECK(depth == Approx(4.0));
  CHECK(px[0] == Approx(7.5 + 16 * 0.25));
  CHECK(px[1] == Approx(8.5 - 17 * 0.125));

  const fs::path listed = nerfstudio_capture(
      "split", R"(, "train_filenames": ["images/a.png", "images/c.png"], "test_filenames": ["./images/b.png"])");
  const gss::Dataset split = gss::Dataset::open(listed.string(), opt);
  CHECK(split.test_views() == std::vector<size_t>{1});
  CHECK(split.train_views() == std::vector<size_t>{0, 2});
  const fs::path partial = nerfstudio_capture("partial", R"(, "train_filenames": ["images/c.png"], "test_filenames": ["images/a.png"])");
  const gss::Dataset two = gss::Dataset::open(partial.string());
  REQUIRE(two.size() == 2);  // b.png is in neither list
  CHECK(two.view(0).name == "images/a.png");
  CHECK(two.test_views() == std::vector<size_t>{0});

  const fs::path wrong = nerfstudio_capture("wrong_size");
  gss::write_image((wrong / "images" / "b.png").string(), half_transparent(8, 8, 0, 0, 1));
  require_input_error([&] { gss::Dataset::open(wrong.string()); },
                  {(wrong / "images" / "b.png").string(), "is 8x8", "transforms.json frames[1] (w, h)", "8x12"});
  const fs::path missing = nerfstudio_capture("missing");
  fs::remove(missing / "images" / "c.png");
  require_input_error([&] { gss::Dataset::open(missing.string()); }, {"1 of 3 images in transforms.json are missing", "images/c.png"});
}

TEST_CASE("nerfstudio capture: distortion is refused, or undistorted exactly like COLMAP's OPENCV", "[train]") {
  const std::string k = R"(, "k1": -0.08, "k2": 0.01, "p1": 0.002, "p2": -0.001)";
  const fs::path dir = nerfstudio_capture("distorted", k, R"(, "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0)");
  require_input_error([&] { gss::Dataset::open(dir.string()); },
                      {"transforms.json frames[0]", "k1 -0.08", "DatasetOptions::undistort"});
  gss::DatasetOptions opt;
  opt.undistort = true;
  const gss::Dataset ns = gss::Dataset::open(dir.string(), opt);

  // The same frame a.png as a COLMAP capture with an OPENCV camera of the same coefficients.
  const fs::path colmap = gss::test::scratch_dir("gss_test_nerfstudio_as_colmap");
  gss::ColmapModel m;
  gss::ColmapCamera cam;
  cam.id = 1;
  cam.model = "OPENCV";
  cam.model_id = 4;
  cam.width = cam.height = kSize;
  cam.params = {16, 17, 7.5, 8.5, -0.08, 0.01, 0.002, -0.001};
  m.cameras[1] = cam;
  gss::ColmapImage im;
  im.id = 1;
  im.camera_id = 1;
  im.name = "a.png";
  m.images.push_back(im);
  fs::create_directories(colmap / "sparse" / "0");
  gss::write_colmap_binary(m, (colmap / "sparse" / "0").string());
  fs::create_directories(colmap / "images");
  fs::copy_file(dir / "images" / "a.png", colmap / "images" / "a.png");
  const gss::Dataset cm = gss::Dataset::open(colmap.string(), opt);

  const gss::Camera& a = ns.view(0).camera;
  const gss::Camera& c = cm.view(0).camera;
  CHECK(a.width == c.width);
  CHECK(a.height == c.height);
  CHECK(a.fx == c.fx);
  CHECK(a.cx == c.cx);
  CHECK(a.cy == c.cy);
  CHECK(ns.image(0).pixels == cm.image(0).pixels);
  CHECK(ns.view(1).camera.width == 8);  // b.png's own zeros: no lens, as it is
  // nerfstudio's radial terms beyond k2 are used too: k3 moves the undistorted camera.
  const fs::path k3 = nerfstudio_capture("k3", k + R"(, "k3": -0.05)", R"(, "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0)");
  const gss::Dataset with_k3 = gss::Dataset::open(k3.string(), opt);
  CHECK(with_k3.image(0).pixels != ns.image(0).pixels);

  const fs::path fisheye = nerfstudio_capture("fisheye", R"(, "camera_model": "OPENCV_FISHEYE", "k1": 0.1)");
  require_input_error([&] { gss::Dataset::open(fisheye.string(), opt); }, {"camera_model: OPENCV_FISHEYE is not supported"});
}

TEST_CASE("nerfstudio capture: ply_file_path gives the initial points", "[train]") {
  const fs::path dir = nerfstudio_capture("points", R"(, "ply_file_path": "sparse_pc.ply")");
  write_text(dir / "sparse_pc.ply",
             "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
             "property uchar red\nproperty uchar green\nproperty uchar blue\nend_header\n0.5 -1 2 255 0 7\n3 4 5 1 2 3\n");
  const gss::Dataset ds = gss::Dataset::open(dir.string());
  REQUIRE(ds.points().size() == 2);
  CHECK(ds.points().xyz[0] == std::array<float, 3>{0.5f, -1.0f, 2.0f});
  CHECK(ds.points().rgb[0] == std::array<uint8_t, 3>{255, 0, 7});
  CHECK(ds.points().rgb[1] == std::array<uint8_t, 3>{1, 2, 3});

  write_text(dir / "sparse_pc.ply",
             "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
             "property float red\nproperty float green\nproperty float blue\nend_header\n0 0 0 1 1 1\n");
  require_input_error([&] { gss::Dataset::open(dir.string()); }, {"sparse_pc.ply", "'red' must be uchar"});
  fs::remove(dir / "sparse_pc.ply");
  require_input_error([&] { gss::Dataset::open(dir.string()); }, {"ply_file_path", "sparse_pc.ply", "does not exist"});
}

TEST_CASE("blender capture: the real lego scene", "[train]") {
  GSS_REQUIRE_SHARED(lego, "nerf_synthetic/lego");
  gss::DatasetOptions opt;
  opt.cache_bytes = 64 << 20;  // the check decodes every frame once; no need to keep them
  const gss::Dataset ds = gss::Dataset::open(lego, opt);
  REQUIRE(ds.size() == 300);
  CHECK(ds.train_views().size() == 100);
  CHECK(ds.test_views().size() == 200);
  CHECK(ds.points().size() == 0);
  for (size_t i = 0; i < ds.size(); ++i) {
    const gss::Camera& c = ds.view(i).camera;
    INFO("view " << ds.view(i).name);
    REQUIRE(c.width == 800);
    REQUIRE(c.height == 800);
    CHECK(c.fx == Approx(1111.111).epsilon(1e-4));  // 400 / tan(0.6911112 / 2)
    const auto centre = gss::camera_centre(c);
    CHECK(std::sqrt(centre[0] * centre[0] + centre[1] * centre[1] + centre[2] * centre[2]) == Approx(4.031).margin(0.005));
    // The rig aims every camera at the origin: in front, near the image centre.
    double depth = 0;
    const auto o = project(c, {0, 0, 0}, &depth);
    CHECK(depth > 3.9);
    CHECK(std::abs(o[0] - 400) < 8);
    CHECK(std::abs(o[1] - 400) < 8);
    // Upright and not mirrored, from the camera position alone: world +Z (up in Blender) rises in the
    // image, and the horizontal direction forward x up lies to the right.
    const double n = std::sqrt(double(centre[0]) * centre[0] + double(centre[1]) * centre[1]);
    const std::array<double, 3> right = {-centre[1] / n * 0.3, centre[0] / n * 0.3, 0};  // (-c) x +Z, scaled
    if (centre[2] < 0.8 * 4.031) CHECK(project(c, {0, 0, 0.3})[1] < o[1] - 20);  // not from nearly overhead
    CHECK(project(c, right)[0] > o[0] + 20);
  }
  // The background is transparent: composited over the default black, a corner is black.
  const gss::Image img = ds.image(ds.test_views().front());
  CHECK(img.pixels[0] == 0.0f);
}
