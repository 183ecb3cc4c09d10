#include "gsscale/synth.h"

#include <omp.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/colmap_write.h"
#include "gsscale/errors.h"
#include "gsscale/image.h"
#include "synth/capture.h"
#include "synth/render.h"
#include "synth/tracks.h"

namespace gss::synth {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

void validate(const SynthOptions& o) {
  if (o.width < 1 || o.height < 1 || o.width > 16384 || o.height > 16384) {
    throw InputError("SynthOptions::width x height " + std::to_string(o.width) + "x" + std::to_string(o.height) +
                     ": width and height must be in 1..16384");
  }
  if (o.views < 0 || o.views > 100000) {
    throw InputError("SynthOptions::views " + std::to_string(o.views) +
                     ": must be in 1..100000 (0: the scene's default)");
  }
  if (o.blocks < 1 || o.blocks > 10000) {
    throw InputError("SynthOptions::blocks " + std::to_string(o.blocks) + ": must be in 1..10000");
  }
  if (o.out_dir.empty()) throw InputError("SynthOptions::out_dir is required");
}

// The folder the capture is built in: a sibling of the target, so the final rename stays on one file system.
fs::path make_staging(const fs::path& target, bool force) {
  std::error_code ec;
  if (fs::exists(target, ec)) {
    if (!fs::is_directory(target, ec)) throw InputError("output '" + target.string() + "' exists and is not a folder");
    if (!fs::is_empty(target, ec) && !force) {
      throw InputError("output folder '" + target.string() + "' is not empty (use SynthOptions::force to replace it)");
    }
  }
  fs::create_directories(target.parent_path(), ec);
  if (ec) throw Error("cannot create '" + target.parent_path().string() + "': " + ec.message());
  std::string pattern = target.string() + ".tmp-XXXXXX";
  if (::mkdtemp(pattern.data()) == nullptr) {
    throw Error("cannot write beside '" + target.string() + "': " + std::strerror(errno));
  }
  return pattern;
}

// Moves the finished capture into place; an existing (empty, or forced) target is moved aside first
// and deleted only after the new one is in place.
void publish(const fs::path& staging, const fs::path& target) {
  std::error_code ec;
  fs::path old;
  if (fs::exists(target, ec)) {
    old = staging.string() + ".old";
    fs::rename(target, old, ec);
    if (ec) throw Error("cannot move the old '" + target.string() + "' aside: " + ec.message());
  }
  fs::rename(staging, target, ec);
  if (ec) {
    std::error_code ignore;
    if (!old.empty()) fs::rename(old, target, ignore);
    throw Error("cannot move the capture into '" + target.string() + "': " + ec.message());
  }
  if (!old.empty()) fs::remove_all(old, ec);
}

std::vector<uint8_t> quantize(const Image& img) {  // as write_image stores PNG values
  std::vector<uint8_t> out(img.pixels.size());
  for (size_t i = 0; i < out.size(); ++i) {
    out[i] = uint8_t(std::lround(std::clamp(img.pixels[i], 0.f, 1.f) * 255.f));
  }
  return out;
}

nlohmann::json report_json(const SynthReport& r) {
  using nlohmann::json;
  json fx = json::object();
  for (const EffectReport& e : r.per_effect) {
    fx[e.name] = {{"enabled", e.enabled},
                  {"declared", e.declared},
                  {"seconds", e.seconds},
                  {"seconds_per_image", r.views ? e.seconds / r.views : 0.0},
                  {"rays", e.rays},
                  {"rays_per_second", e.seconds > 0 ? double(e.rays) / e.seconds : 0.0}};
  }
  json j = {{"scene", r.scene},
            {"seed", r.seed},
            {"size", {r.width, r.height}},
            {"views", r.views},
            {"effects", r.effects},
            {"per_effect", fx},
            {"passes",
             {{"build_seconds", r.build_seconds},
              {"primary", {{"seconds", r.primary_seconds}, {"rays", r.primary_rays}}},
              {"tracks", {{"seconds", r.tracks_seconds}, {"rays", r.track_rays}}},
              {"write_seconds", r.write_seconds}}},
            {"totals",
             {{"seconds", r.total_seconds},
              {"seconds_per_image", r.views ? r.total_seconds / r.views : 0.0},
              {"rays", r.total_rays},
              {"rays_per_second", r.rays_per_second},
              {"images", r.views},
              {"triangles", r.triangles},
              {"surface_area", r.surface_area},
              {"sampled_points", r.sampled_points},
              {"points3D", r.points3d},
              {"observations", r.observations}}},
            {"visible_fraction",
             {{"mean", r.visible_fraction_mean}, {"min", r.visible_fraction_min}, {"max", r.visible_fraction_max}}},
            {"threads", omp_get_max_threads()}};
  if (r.scene == "city-aerial") j["blocks"] = r.blocks;
  j["background"] = r.background ? json(*r.background) : json(nullptr);
  return j;
}

}  // namespace

const EffectReport& SynthReport::effect(const std::string& name) const {
  for (const EffectReport& e : per_effect) {
    if (e.name == name) return e;
  }
  throw Error("no effect named '" + name + "'");
}

std::string describe_effects() {
  std::string s;
  for (const EffectInfo& e : effect_table()) {
    char line[200];
    std::snprintf(line, sizeof line, "%-12s %s\n", e.name, e.description);
    s += line;
  }
  return s;
}

SynthReport generate_capture(const SynthOptions& o) {
  const auto t_start = Clock::now();
  validate(o);
  Scene scene = make_scene(o.scene, o.seed, o.blocks);
  const EffectSet fx = o.effects.empty() ? scene.preset : parse_effects(o.effects, scene.preset);
  const int views = o.views > 0 ? o.views : scene.default_views;
  const fs::path target = fs::absolute(fs::path(o.out_dir)).lexically_normal();
  if (target.filename().empty() || target == target.root_path()) throw InputError("bad output folder '" + o.out_dir + "'");
  const fs::path staging = make_staging(target, o.force);

  SynthReport rep;
  try {
    CaptureStats stats;
    const auto t_build = Clock::now();
    const Tracer tracer(scene.mesh);
    stats.build_seconds = seconds_since(t_build);
    const Intrinsics k = make_intrinsics(o.width, o.height, scene.fov_y_deg);
    const std::vector<Pose> poses = make_rig(scene, views, o.seed);

    fs::create_directories(staging / "images");
    std::vector<std::string> names(poses.size());
    std::vector<ViewImage> pixels(poses.size());
    for (size_t v = 0; v < poses.size(); ++v) {
      char name[32];
      std::snprintf(name, sizeof name, "view_%05zu.png", v);
      names[v] = name;
      const Image img = render_view(scene, tracer, k, poses[v], fx, o.seed, int(v), &stats);
      const auto t_write = Clock::now();
      write_image((staging / "images" / name).string(), img);
      pixels[v].rgb = quantize(img);
      stats.write.seconds += seconds_since(t_write);
      if (o.on_view) o.on_view(v + 1, poses.size());
    }

    TrackSummary ts;
    const ColmapModel model = build_model(scene, tracer, k, poses, names, pixels, fx, o.seed, &stats, &ts);
    const auto t_write = Clock::now();
    fs::create_directories(staging / "sparse" / "0");
    write_colmap_binary(model, (staging / "sparse" / "0").string());
    if (o.text) write_colmap_text(model, (staging / "sparse" / "0").string());
    stats.write.seconds += seconds_since(t_write);

    rep.scene = scene.name;
    rep.effects = fx.to_string();
    rep.views = int(poses.size());
    rep.width = o.width;
    rep.height = o.height;
    rep.blocks = scene.blocks;
    if (!fx.has(Effect::kSky) && !fx.has(Effect::kExposure) && !fx.has(Effect::kNoise)) {
      // The renderer's encoding of a miss (gamma 1/2.2 in float), then the 8-bit quantization.
      std::array<double, 3> bg;
      const Vec3& b = scene.background;
      const double linear[3] = {b.x, b.y, b.z};
      for (int c = 0; c < 3; ++c)
        bg[c] = double(std::lround(std::pow(std::clamp(float(linear[c]), 0.f, 1.f), 1 / 2.2f) * 255.f)) / 255.0;
      rep.background = bg;
    }
    rep.seed = o.seed;
    rep.triangles = scene.mesh.triangle_count();
    for (size_t t = 0; t < scene.mesh.triangle_count(); ++t) rep.surface_area += scene.mesh.triangle_area(t);
    rep.sampled_points = ts.sampled;
    rep.points3d = ts.points;
    rep.observations = ts.observations;
    rep.visible_fraction_mean = ts.visible_fraction_mean;
    rep.visible_fraction_min = ts.visible_fraction_min;
    rep.visible_fraction_max = ts.visible_fraction_max;
    double ray_seconds = stats.primary.seconds + stats.tracks.seconds;
    for (const EffectInfo& e : effect_table()) {
      const PassCost& c = stats.of(e.id);
      rep.per_effect.push_back({e.name, fx.has(e.id), scene.preset.has(e.id), c.seconds, c.rays});
      if (c.rays > 0) ray_seconds += c.seconds;
    }
    rep.primary_seconds = stats.primary.seconds;
    rep.primary_rays = stats.primary.rays;
    rep.tracks_seconds = stats.tracks.seconds;
    rep.track_rays = stats.tracks.rays;
    rep.build_seconds = stats.build_seconds;
    rep.total_rays = stats.total_rays();
    rep.rays_per_second = ray_seconds > 0 ? double(rep.total_rays) / ray_seconds : 0;

    const auto t_json = Clock::now();
    rep.total_seconds = seconds_since(t_start);
    rep.write_seconds = stats.write.seconds + seconds_since(t_json);
    std::ofstream json_out(staging / "scene.json");
    json_out << report_json(rep).dump(2) << "\n";
    json_out.close();
    if (!json_out) throw Error("cannot write '" + (staging / "scene.json").string() + "'");
    publish(staging, target);
  } catch (...) {
    std::error_code ec;
    fs::remove_all(staging, ec);
    throw;
  }
  return rep;
}

}  // namespace gss::synth
