// gsscale::synth (a component of its own: find_package(gsscale CONFIG REQUIRED COMPONENTS synth), link
// gsscale::synth; it brings Embree): synthetic COLMAP captures ray traced from procedural scenes.
//
//   gss::synth::SynthOptions o;
//   o.scene = "object";  o.out_dir = "capture";  o.views = 16;  o.width = 128;  o.height = 96;
//   gss::synth::SynthReport r = gss::synth::generate_capture(o);  // capture/images, capture/sparse/0, scene.json
//
// The output appears in place only when complete; gss::InputError for bad options (nothing is written).
#pragma once
#include "gsscale/errors.h"
#include "synth/synth.h"
