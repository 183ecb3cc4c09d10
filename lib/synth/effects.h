// The optional simulation passes ("effects"). Each scene declares the ones it needs in its preset;
// --effects replaces or edits that list. An effect that is off runs no pass and casts no rays.
#pragma once
#include <array>
#include <string>
#include <vector>

namespace gss::synth {

enum class Effect {
  kDirect,      // Lambert shading from the scene's light
  kShadows,     // shadow rays toward the light (needs direct)
  kAo,          // ambient occlusion rays
  kIndirect,    // one diffuse bounce
  kSpecular,    // Blinn-Phong highlights (view dependent)
  kTextures,    // procedural solid textures on the albedo
  kSky,         // sky gradient and sun disc for rays that miss
  kAa,          // N jittered samples per pixel
  kNoise,       // sensor noise (read + shot)
  kExposure,    // per-image exposure gain
  kPoseNoise,   // perturbed poses in the written model
  kPointNoise,  // perturbed points3D in the written model
  kCount
};
constexpr int kEffectCount = static_cast<int>(Effect::kCount);

struct EffectInfo {
  Effect id;
  const char* name;
  const char* description;
};
const std::array<EffectInfo, kEffectCount>& effect_table();
const char* effect_name(Effect e);

struct EffectSet {
  std::array<bool, kEffectCount> on{};
  int aa_samples = 4;  // samples per pixel when aa is on ("aa=N" sets it)

  bool has(Effect e) const { return on[static_cast<int>(e)]; }
  void set(Effect e, bool v) { on[static_cast<int>(e)] = v; }
  std::string to_string() const;  // "direct,shadows,aa=4", or "none"
};

// Parses "a,b,c" (replaces the preset), "+a,-b" (edits the preset), "none", or "preset"; "aa=N" sets the
// sample count. Throws gss::InputError naming an unknown effect and listing the known ones.
EffectSet parse_effects(const std::string& list, const EffectSet& preset);

}  // namespace gss::synth
