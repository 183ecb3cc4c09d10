// The sparse model: points sampled on the surface, kept where at least two views see them, with real
// tracks (a visibility ray from each point to each camera whose frustum holds it), colours from the
// rendered images, and optional pose / point noise applied only to what is written.
#pragma once
#include <cstdint>
#include <vector>

#include "core/colmap.h"
#include "synth/capture.h"
#include "synth/effects.h"
#include "synth/scene.h"
#include "synth/stats.h"
#include "synth/tracer.h"

namespace gss::synth {

struct ViewImage {
  std::vector<uint8_t> rgb;  // [H, W, 3] as written to the PNG, for point colours
};

struct TrackSummary {
  size_t sampled = 0;        // surface points before the two-view filter
  size_t points = 0;         // points3D written
  size_t observations = 0;   // 2D points over all images
  double visible_fraction_mean = 0, visible_fraction_min = 0, visible_fraction_max = 0;
};

// Image i gets id i + 1 and `names[i]`; one PINHOLE camera (id 1) is shared by all views.
ColmapModel build_model(const Scene& scene, const Tracer& tracer, const Intrinsics& k, const std::vector<Pose>& poses,
                        const std::vector<std::string>& names, const std::vector<ViewImage>& images,
                        const EffectSet& effects, uint64_t seed, CaptureStats* stats, TrackSummary* summary);

}  // namespace gss::synth
