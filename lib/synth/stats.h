// What a capture cost: seconds and rays per effect pass, plus the passes every capture runs.
#pragma once
#include <array>
#include <atomic>
#include <cstdint>

#include "synth/effects.h"

namespace gss::synth {

struct PassCost {
  double seconds = 0;
  uint64_t rays = 0;
};

struct CaptureStats {
  std::array<PassCost, kEffectCount> effects{};  // stays zero for an effect that is off
  PassCost primary;   // camera rays and resolving samples into pixels
  PassCost tracks;    // surface sampling and the visibility rays behind every track
  PassCost write;     // PNG and model files
  double build_seconds = 0;  // scene meshing and the Embree BVH

  PassCost& of(Effect e) { return effects[static_cast<int>(e)]; }
  const PassCost& of(Effect e) const { return effects[static_cast<int>(e)]; }
  uint64_t total_rays() const {
    uint64_t n = primary.rays + tracks.rays;
    for (const PassCost& c : effects) n += c.rays;
    return n;
  }
};

}  // namespace gss::synth
