// Renders one view as a sequence of passes over a band of samples: primary rays first, then one pass per
// enabled effect (each timed and ray-counted on its own), then the resolve into pixels.
#pragma once
#include <cstdint>

#include "gsscale/image.h"
#include "synth/capture.h"
#include "synth/effects.h"
#include "synth/scene.h"
#include "synth/stats.h"
#include "synth/tracer.h"

namespace gss::synth {

// An RGB image in display values 0..1 (gamma applied), deterministic for (seed, view).
Image render_view(const Scene& scene, const Tracer& tracer, const Intrinsics& k, const Pose& pose,
                  const EffectSet& effects, uint64_t seed, int view, CaptureStats* stats);

}  // namespace gss::synth
