// gsscale::synth (a component of its own: find_package(gsscale CONFIG REQUIRED COMPONENTS synth), link
// gsscale::synth; it brings Embree): synthetic COLMAP captures ray traced from procedural scenes.
//
//   gss::synth::SynthOptions o;
//   o.scene = "object";  o.out_dir = "capture";  o.views = 16;  o.width = 128;  o.height = 96;
//   gss::synth::SynthReport r = gss::synth::generate_capture(o);  // capture/images, capture/sparse/0, scene.json
//
// The output appears in place only when complete; gss::InputError for bad options (nothing is written).
#pragma once
#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "gsscale/errors.h"

namespace gss::synth {

struct SynthOptions {
  std::string scene;         // object | room | city-aerial
  std::string out_dir;
  int views = 0;             // 0: the scene's default
  int width = 320, height = 240;
  std::string effects;       // empty: the scene's preset; see parse_effects for the syntax
  uint64_t seed = 1;
  int blocks = 1;            // city-aerial size
  bool text = false;         // also write the text model
  bool force = false;        // replace a non-empty out_dir
  // Called after each view is rendered (done of total): the caller shows progress; the library prints nothing.
  std::function<void(size_t done, size_t total)> on_view;
};

struct EffectReport {
  std::string name;
  bool enabled = false;
  bool declared = false;     // in the scene's preset
  double seconds = 0;        // over all views; 0 when off
  uint64_t rays = 0;
};

struct SynthReport {
  std::string scene, effects;
  int views = 0, width = 0, height = 0, blocks = 0;
  uint64_t seed = 0;
  size_t triangles = 0, sampled_points = 0, points3d = 0, observations = 0;
  double surface_area = 0;
  double visible_fraction_mean = 0, visible_fraction_min = 0, visible_fraction_max = 0;
  std::vector<EffectReport> per_effect;  // every known effect, in --list-effects order
  double primary_seconds = 0, tracks_seconds = 0, write_seconds = 0, build_seconds = 0, total_seconds = 0;
  uint64_t primary_rays = 0, track_rays = 0, total_rays = 0;
  double rays_per_second = 0;            // all rays over the seconds spent in ray-casting passes
  // The value a pixel that sees no surface holds in every written image (the 8-bit value / 255, sRGB
  // encoded like the rest), the colour to train against (gsscale-train --background); absent when it
  // varies (the sky, exposure or noise effects).
  std::optional<std::array<double, 3>> background;

  const EffectReport& effect(const std::string& name) const;  // throws gss::Error for an unknown name
};

// Throws gss::InputError for bad options, an unknown scene or effect, or an existing non-empty out_dir
// (without force); gss::Error when the output cannot be written. On any failure nothing is left behind.
SynthReport generate_capture(const SynthOptions& options);

// "name  description" lines for --list-effects.
std::string describe_effects();

}  // namespace gss::synth
