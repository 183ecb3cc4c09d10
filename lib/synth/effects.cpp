#include "synth/effects.h"

#include <cstdlib>
#include <sstream>

#include "gsscale/errors.h"

namespace gss::synth {

const std::array<EffectInfo, kEffectCount>& effect_table() {
  static const std::array<EffectInfo, kEffectCount> table = {{
      {Effect::kDirect, "direct", "direct light with Lambert shading (no rays; unlit albedo when off)"},
      {Effect::kShadows, "shadows", "hard shadows: one shadow ray per lit sample toward the light"},
      {Effect::kAo, "ao", "ambient occlusion: 4 cosine-weighted rays per sample darken the ambient term"},
      {Effect::kIndirect, "indirect", "one-bounce diffuse indirect light: one bounce ray (+ its shadow ray)"},
      {Effect::kSpecular, "specular", "view-dependent Blinn-Phong highlights, so SH degree matters"},
      {Effect::kTextures, "textures", "procedural solid textures (checkers, bricks, noise) on the albedo"},
      {Effect::kSky, "sky", "sky gradient and sun disc behind the scene (flat grey when off)"},
      {Effect::kAa, "aa", "antialiasing: N jittered samples per pixel (aa=N, default 4)"},
      {Effect::kNoise, "noise", "sensor noise: read noise plus signal-dependent shot noise"},
      {Effect::kExposure, "exposure", "per-image exposure change (gain 0.7..1.4)"},
      {Effect::kPoseNoise, "pose-noise", "pose noise in the written model (~0.2 deg, ~0.2% of scene size)"},
      {Effect::kPointNoise, "point-noise", "point noise in the written points3D (~0.3% of scene size)"},
  }};
  return table;
}

const char* effect_name(Effect e) { return effect_table()[static_cast<int>(e)].name; }

std::string EffectSet::to_string() const {
  std::string s;
  for (const EffectInfo& info : effect_table()) {
    if (!has(info.id)) continue;
    if (!s.empty()) s += ",";
    s += info.name;
    if (info.id == Effect::kAa) s += "=" + std::to_string(aa_samples);
  }
  return s.empty() ? "none" : s;
}

namespace {

std::string known_names() {
  std::string s;
  for (const EffectInfo& info : effect_table()) s += (s.empty() ? "" : ", ") + std::string(info.name);
  return s;
}

const EffectInfo* find_effect(const std::string& name) {
  for (const EffectInfo& info : effect_table()) {
    if (name == info.name) return &info;
  }
  return nullptr;
}

}  // namespace

EffectSet parse_effects(const std::string& list, const EffectSet& preset) {
  std::vector<std::string> items;
  std::stringstream in(list);
  for (std::string item; std::getline(in, item, ',');) {
    while (!item.empty() && item.front() == ' ') item.erase(item.begin());
    while (!item.empty() && item.back() == ' ') item.pop_back();
    if (!item.empty()) items.push_back(item);
  }
  if (items.empty()) throw InputError("SynthOptions::effects: empty list (use 'none' for no effects)");

  // Edits (+x / -x) start from the preset; a plain list replaces it. Mixing the two is ambiguous.
  const bool edits = items[0][0] == '+' || items[0][0] == '-';
  EffectSet out = edits ? preset : EffectSet{};
  out.aa_samples = preset.aa_samples;
  for (const std::string& raw : items) {
    if (raw == "none" || raw == "preset") {
      if (items.size() != 1) throw InputError("SynthOptions::effects: '" + raw + "' must stand alone");
      return raw == "none" ? EffectSet{} : preset;
    }
    const bool is_edit = raw[0] == '+' || raw[0] == '-';
    if (is_edit != edits)
      throw InputError("SynthOptions::effects: mix of a plain list and +/- edits in '" + list + "'");
    std::string name = is_edit ? raw.substr(1) : raw;
    std::string value;
    if (const size_t eq = name.find('='); eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
    }
    const EffectInfo* info = find_effect(name);
    if (info == nullptr) {
      throw InputError("SynthOptions::effects: unknown effect '" + name + "' (known: " + known_names() + ")");
    }
    if (!value.empty()) {
      char* end = nullptr;
      const long n = std::strtol(value.c_str(), &end, 10);
      if (info->id != Effect::kAa || *end != '\0' || n < 1 || n > 256) {
        throw InputError("SynthOptions::effects: '" + raw + "': only aa takes a value, a sample count in 1..256");
      }
      out.aa_samples = static_cast<int>(n);
    }
    out.set(info->id, raw[0] != '-');
  }
  return out;
}

}  // namespace gss::synth
