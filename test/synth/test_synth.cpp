// gsscale-synth: model round trip (binary and text), reprojection of every track, determinism, effect
// toggles (an effect that is off costs nothing), visible fraction of a tiny city, and error cases (one per
// malformed option: scene, effects, views, size, blocks, output folder).
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <string>

#include "core/colmap.h"
#include "core/colmap_write.h"
#include "gsscale/errors.h"
#include "gsscale/image.h"
#include "support/test_data.h"
#include "gsscale/synth.h"

namespace fs = std::filesystem;
using gss::synth::SynthOptions;
using gss::synth::SynthReport;

namespace {

SynthOptions tiny(const std::string& scene, const fs::path& out) {
  SynthOptions o;
  o.scene = scene;
  o.out_dir = out.string();
  o.width = 64;
  o.height = 48;
  o.views = 4;
  return o;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// All image bytes and model files of a capture, keyed by relative path.
std::map<std::string, std::string> capture_bytes(const fs::path& dir) {
  std::map<std::string, std::string> out;
  for (const auto& e : fs::recursive_directory_iterator(dir)) {
    if (e.is_regular_file() && e.path().filename() != "scene.json") {
      out[fs::relative(e.path(), dir).string()] = slurp(e.path());
    }
  }
  return out;
}

// Max distance between each track's 2D point and the projection of its point3D through the written camera.
double max_reprojection_error(const gss::ColmapModel& m) {
  std::map<uint32_t, const gss::ColmapImage*> by_id;
  for (const auto& im : m.images) by_id[im.id] = &im;
  double worst = 0;
  for (const gss::ColmapPoint& p : m.points) {
    for (const auto& [image_id, idx] : p.track) {
      const gss::ColmapImage& im = *by_id.at(image_id);
      const gss::Camera cam = gss::pinhole_camera(m, im);
      const double* q = im.qvec;
      // R from the quaternion in double, independent of the writer's float camera.
      const double w = q[0], x = q[1], y = q[2], z = q[3];
      const double R[9] = {1 - 2 * (y * y + z * z), 2 * (x * y - w * z),     2 * (x * z + w * y),
                           2 * (x * y + w * z),     1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
                           2 * (x * z - w * y),     2 * (y * z + w * x),     1 - 2 * (x * x + y * y)};
      double c[3];
      for (int i = 0; i < 3; ++i) c[i] = R[3 * i] * p.xyz[0] + R[3 * i + 1] * p.xyz[1] + R[3 * i + 2] * p.xyz[2] + im.tvec[i];
      REQUIRE(c[2] > 0);
      const double u = cam.fx * c[0] / c[2] + cam.cx, v = cam.fy * c[1] / c[2] + cam.cy;
      REQUIRE(im.point3d_ids.at(idx) == int64_t(p.id));
      worst = std::max(worst, std::hypot(u - im.xys[idx][0], v - im.xys[idx][1]));
    }
  }
  return worst;
}

void require_same_model(const gss::ColmapModel& a, const gss::ColmapModel& b) {
  REQUIRE(a.cameras.size() == b.cameras.size());
  for (const auto& [id, cam] : a.cameras) {
    const gss::ColmapCamera& o = b.cameras.at(id);
    CHECK(cam.model == o.model);
    CHECK(cam.width == o.width);
    CHECK(cam.height == o.height);
    CHECK(cam.params == o.params);
  }
  REQUIRE(a.images.size() == b.images.size());
  for (size_t i = 0; i < a.images.size(); ++i) {
    const gss::ColmapImage &x = a.images[i], &y = b.images[i];
    CHECK(x.id == y.id);
    CHECK(x.name == y.name);
    for (int k = 0; k < 4; ++k) CHECK(x.qvec[k] == y.qvec[k]);
    for (int k = 0; k < 3; ++k) CHECK(x.tvec[k] == y.tvec[k]);
    CHECK(x.xys == y.xys);
    CHECK(x.point3d_ids == y.point3d_ids);
  }
  REQUIRE(a.points.size() == b.points.size());
  for (size_t i = 0; i < a.points.size(); ++i) {
    const gss::ColmapPoint &p = a.points[i], &q = b.points[i];
    CHECK(p.id == q.id);
    for (int k = 0; k < 3; ++k) CHECK(p.xyz[k] == q.xyz[k]);
    for (int k = 0; k < 3; ++k) CHECK(p.rgb[k] == q.rgb[k]);
    CHECK(p.error == q.error);
    CHECK(p.track == q.track);
  }
}

}  // namespace

TEST_CASE("synth: the written model reads back (binary and text) and every track reprojects", "[synth]") {
  const fs::path dir = gss::test::scratch_dir("synth_roundtrip");
  SynthOptions o = tiny("object", dir / "cap");
  o.text = true;
  const SynthReport r = gss::synth::generate_capture(o);
  const fs::path model_dir = dir / "cap" / "sparse" / "0";
  const gss::ColmapModel bin = gss::read_colmap_binary(model_dir.string());
  const gss::ColmapModel txt = gss::read_colmap_text(model_dir.string());
  require_same_model(bin, txt);

  REQUIRE(bin.cameras.size() == 1);
  CHECK(bin.cameras.begin()->second.model == "PINHOLE");
  REQUIRE(bin.images.size() == 4);
  REQUIRE(bin.points.size() == r.points3d);
  REQUIRE(r.points3d > 100);
  for (const auto& im : bin.images) CHECK(fs::exists(dir / "cap" / "images" / im.name));
  size_t obs = 0;
  for (const auto& p : bin.points) {
    CHECK(p.track.size() >= 2);
    CHECK(p.error < 1e-6);
    obs += p.track.size();
  }
  CHECK(obs == r.observations);
  CHECK(max_reprojection_error(bin) < 0.5);
  CHECK(fs::exists(dir / "cap" / "scene.json"));

  // A model written by write_colmap_model (atomic folder) reads back the same; an occupied folder is refused.
  const fs::path again = dir / "again";
  gss::write_colmap_model(bin, again.string(), true);
  require_same_model(bin, gss::read_colmap_model(again.string()));
  CHECK_THROWS_AS(gss::write_colmap_model(bin, again.string()), gss::Error);
  fs::remove_all(dir);
}

TEST_CASE("synth: same seed gives the same bytes, another seed does not", "[synth]") {
  const fs::path dir = gss::test::scratch_dir("synth_determinism");
  SynthOptions o = tiny("room", dir / "a");
  o.views = 3;
  gss::synth::generate_capture(o);
  o.out_dir = (dir / "b").string();
  gss::synth::generate_capture(o);
  o.out_dir = (dir / "c").string();
  o.seed = 2;
  gss::synth::generate_capture(o);
  const auto a = capture_bytes(dir / "a"), b = capture_bytes(dir / "b"), c = capture_bytes(dir / "c");
  REQUIRE(a.size() == 3 + 3);  // three images, three model files
  CHECK(a == b);
  CHECK(a != c);
  fs::remove_all(dir);
}

TEST_CASE("synth: the reported background is the value of every pixel that sees nothing", "[synth]") {
  const fs::path dir = gss::test::scratch_dir("synth_background");
  SynthOptions o = tiny("object", dir / "flat");
  o.effects = "-sky";
  const SynthReport flat = gss::synth::generate_capture(o);
  REQUIRE(flat.background.has_value());
  // The object's cameras frame it from 30 degrees up or more: the top image corners see past it.
  size_t corners = 0;
  for (const auto& e : fs::directory_iterator(dir / "flat" / "images")) {
    const gss::Image img = gss::read_image(e.path().string());
    for (const int x : {0, img.width - 1})
      for (int c = 0; c < 3; ++c) {
        CHECK(img.pixels[size_t(x) * 3 + c] == Approx((*flat.background)[c]).margin(1e-7));
        ++corners;
      }
  }
  CHECK(corners == 4 * 2 * 3);
  CHECK((*flat.background)[0] == Approx(186.0 / 255));  // 0.5 linear, gamma 1/2.2, 8 bits
  CHECK(slurp(dir / "flat" / "scene.json").find("\"background\"") != std::string::npos);
  // The sky, exposure and noise each make the miss colour vary: no single background then.
  for (const char* effects : {"preset", "-sky,+exposure", "-sky,+noise"}) {
    o.effects = effects;
    o.out_dir = (dir / "varying").string();
    o.force = true;
    CHECK_FALSE(gss::synth::generate_capture(o).background.has_value());
  }
  fs::remove_all(dir);
}

TEST_CASE("synth: each effect toggles, and an effect that is off costs nothing", "[synth]") {
  const fs::path dir = gss::test::scratch_dir("synth_effects");
  // Every effect but the one under test is off, so a difference is the effect's alone; a base with
  // direct light lets shadows and specular show.
  const std::map<std::string, std::string> with = {
      {"direct", "direct"},           {"shadows", "direct,shadows"}, {"ao", "direct,ao"},
      {"indirect", "direct,indirect"}, {"specular", "direct,specular"}, {"textures", "direct,textures"},
      {"sky", "direct,sky"},          {"aa", "direct,aa=2"},         {"noise", "direct,noise"},
      {"exposure", "direct,exposure"}, {"pose-noise", "direct,pose-noise"}, {"point-noise", "direct,point-noise"}};
  const char* ray_casting[] = {"shadows", "ao", "indirect", "aa"};
  int run = 0;
  for (const auto& [effect, list] : with) {
    INFO("effect " << effect);
    SynthOptions o = tiny("object", dir / ("on" + std::to_string(run)));
    o.views = 2;
    o.width = 48;
    o.height = 36;
    o.effects = list;
    const SynthReport on = gss::synth::generate_capture(o);
    o.out_dir = (dir / ("off" + std::to_string(run))).string();
    o.effects = effect == "direct" ? "none" : "direct";
    const SynthReport off = gss::synth::generate_capture(o);
    ++run;
    CHECK(on.effect(effect).enabled);
    CHECK_FALSE(off.effect(effect).enabled);
    CHECK(off.effect(effect).seconds == 0);
    CHECK(off.effect(effect).rays == 0);
    for (const char* name : ray_casting) {
      if (effect == name) CHECK(on.effect(effect).rays > 0);
    }
    // The effect changes what is written: images, or for the model noises the model.
    CHECK(capture_bytes(o.out_dir) != capture_bytes(dir / ("on" + std::to_string(run - 1))));
  }
  // The object preset does not declare indirect light or noise: nothing of theirs runs.
  const SynthReport preset = gss::synth::generate_capture(tiny("object", dir / "preset"));
  CHECK(preset.effect("shadows").rays > 0);
  CHECK_FALSE(preset.effect("indirect").declared);
  CHECK(preset.effect("indirect").rays == 0);
  CHECK(preset.effect("indirect").seconds == 0);
  CHECK(preset.effect("noise").seconds == 0);
  // Removing shadows from the preset: no shadow rays at all.
  SynthOptions o = tiny("object", dir / "noshadow");
  o.effects = "-shadows";
  const SynthReport noshadow = gss::synth::generate_capture(o);
  CHECK(noshadow.effect("shadows").rays == 0);
  CHECK(noshadow.effect("ao").rays > 0);
  fs::remove_all(dir);
}

TEST_CASE("synth: a tiny city's views each see a small part of it", "[synth]") {
  const fs::path dir = gss::test::scratch_dir("synth_city");
  SynthOptions o = tiny("city-aerial", dir / "city");
  o.blocks = 9;
  o.views = 20;
  const SynthReport r = gss::synth::generate_capture(o);
  CHECK(r.blocks == 9);
  CHECK(r.points3d > 0.2 * r.sampled_points);  // the rest is seen by fewer than two of the 20 views
  CHECK(r.visible_fraction_mean > 0.02);
  CHECK(r.visible_fraction_mean < 0.35);
  CHECK(r.visible_fraction_max < 0.6);
  CHECK(r.effect("ao").rays == 0);  // the city preset has no ambient occlusion
  const gss::ColmapModel m = gss::read_colmap_model((dir / "city").string());
  CHECK(max_reprojection_error(m) < 0.5);
  fs::remove_all(dir);
}

TEST_CASE("synth: bad input is refused and leaves nothing behind", "[synth]") {
  const fs::path dir = gss::test::scratch_dir("synth_errors");
  auto leftovers = [&] {
    size_t n = 0;
    for (const auto& e : fs::directory_iterator(dir)) n += e.path().filename() != "full";
    return n;
  };
  CHECK_THROWS_AS(gss::synth::generate_capture(tiny("castle", dir / "x")), gss::InputError);
  SynthOptions o = tiny("object", dir / "x");
  o.effects = "direct,glitter";
  CHECK_THROWS_WITH(gss::synth::generate_capture(o), Catch::Contains("unknown effect 'glitter'"));
  o.effects = "aa=0";
  CHECK_THROWS_AS(gss::synth::generate_capture(o), gss::InputError);
  o.effects = "direct,+ao";
  CHECK_THROWS_AS(gss::synth::generate_capture(o), gss::InputError);
  o.effects = "";
  o.width = 0;
  CHECK_THROWS_AS(gss::synth::generate_capture(o), gss::InputError);
  CHECK(leftovers() == 0);

  // An existing non-empty folder is refused (and kept); --force replaces it.
  fs::create_directories(dir / "full");
  std::ofstream(dir / "full" / "keep.txt") << "mine";
  SynthOptions f = tiny("object", dir / "full");
  f.views = 2;
  CHECK_THROWS_WITH(gss::synth::generate_capture(f), Catch::Contains("not empty"));
  CHECK(fs::exists(dir / "full" / "keep.txt"));
  CHECK(leftovers() == 0);
  f.force = true;
  gss::synth::generate_capture(f);
  CHECK_FALSE(fs::exists(dir / "full" / "keep.txt"));
  CHECK(fs::exists(dir / "full" / "sparse" / "0" / "images.bin"));
  CHECK(leftovers() == 0);

  // An output below a file cannot be created.
  std::ofstream(dir / "afile") << "x";
  CHECK_THROWS_AS(gss::synth::generate_capture(tiny("object", dir / "afile" / "cap")), gss::Error);
  fs::remove(dir / "afile");
  CHECK(leftovers() == 0);
  fs::remove_all(dir);
}

TEST_CASE("synth: COLMAP itself reads the model, where it is installed", "[synth]") {
  if (std::system("command -v colmap > /dev/null 2>&1") != 0) {
    WARN("skipped: the colmap binary is not installed");
    return;
  }
  const fs::path dir = gss::test::scratch_dir("synth_colmap");
  gss::synth::generate_capture(tiny("object", dir / "cap"));
  const std::string cmd = "colmap model_analyzer --path '" + (dir / "cap" / "sparse" / "0").string() + "' > '" +
                          (dir / "log.txt").string() + "' 2>&1";
  CHECK(std::system(cmd.c_str()) == 0);
  CHECK(slurp(dir / "log.txt").find("Points") != std::string::npos);
  fs::remove_all(dir);
}

TEST_CASE("synth: each malformed option gets one error naming it, and nothing is written", "[synth]") {
  const fs::path dir = gss::test::scratch_dir("synth_bad_options");
  auto refused = [&](const SynthOptions& o, const std::string& says) {
    CHECK_THROWS_WITH(gss::synth::generate_capture(o), Catch::Contains(says));
    CHECK(fs::is_empty(dir));
  };
  refused(tiny("castle", dir / "x"), "unknown scene 'castle' (known: object, room, city-aerial)");
  refused(tiny("", dir / "x"), "unknown scene ''");

  SynthOptions o = tiny("room", dir / "x");
  o.effects = "+glitter";
  refused(o, "unknown effect 'glitter' (known: direct, shadows");
  o.effects = ",,";
  refused(o, "SynthOptions::effects: empty list");
  o.effects = "none,ao";
  refused(o, "'none' must stand alone");
  o.effects = "shadows=2";
  refused(o, "only aa takes a value");
  o.effects = "aa=x";
  refused(o, "only aa takes a value");

  o = tiny("object", dir / "x");
  o.views = -1;
  refused(o, "SynthOptions::views -1: must be in 1..100000");
  o.views = 100001;
  refused(o, "SynthOptions::views 100001: must be in 1..100000");
  o = tiny("object", dir / "x");
  o.width = 16385;
  refused(o, "SynthOptions::width x height 16385x48: width and height must be in 1..16384");
  o.width = 64;
  o.height = -3;
  refused(o, "SynthOptions::width x height 64x-3");
  o = tiny("city-aerial", dir / "x");
  o.blocks = 0;
  refused(o, "SynthOptions::blocks 0: must be in 1..10000");

  o = tiny("object", "");
  refused(o, "SynthOptions::out_dir is required");
  o = tiny("object", "/");
  refused(o, "bad output folder '/'");
  // Unwritable outputs (chmod does not stop root, so these use places no one can write to): the error
  // names the folder.
  std::ofstream(dir / "afile") << "x";
  CHECK_THROWS_WITH(gss::synth::generate_capture(tiny("object", dir / "afile")), Catch::Contains("is not a folder"));
  CHECK_THROWS_WITH(gss::synth::generate_capture(tiny("object", dir / "afile" / "cap")),
                    Catch::Contains("cannot create '" + (dir / "afile").string() + "'"));
  CHECK_THROWS_WITH(gss::synth::generate_capture(tiny("object", "/proc/gsscale_synth_test/cap")),
                    Catch::Contains("/proc/gsscale_synth_test"));
  fs::remove(dir / "afile");
  CHECK(fs::is_empty(dir));
  fs::remove_all(dir);
}
