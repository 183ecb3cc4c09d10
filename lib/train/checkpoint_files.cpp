#include "train/checkpoint_files.h"

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>

#include "gsscale/errors.h"
#include "gsscale/gaussians.h"

namespace gss {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// An integer field in [lo, hi]. Checked before any conversion: a float or out-of-range value converted to
// int would be undefined behaviour.
int64_t integer_field(const json& state, const char* key, int64_t lo, int64_t hi, const std::string& file) {
  const auto it = state.find(key);
  if (it == state.end()) throw InputError(file + ": field '" + key + "' is missing");
  if (!it->is_number_integer()) throw InputError(file + ": field '" + key + "' is not an integer");
  const bool in_range = it->is_number_unsigned() ? (it->get<uint64_t>() <= static_cast<uint64_t>(hi) &&
                                                    (lo <= 0 || it->get<uint64_t>() >= static_cast<uint64_t>(lo)))
                                                 : (it->get<int64_t>() >= lo && it->get<int64_t>() <= hi);
  if (!in_range) {
    throw InputError(file + ": field '" + key + "' = " + it->dump() + " is outside " + std::to_string(lo) + ".." +
                     std::to_string(hi));
  }
  return it->get<int64_t>();
}

std::string string_field(const json& state, const char* key, const std::string& file) {
  const auto it = state.find(key);
  if (it == state.end() || !it->is_string()) throw InputError(file + ": field '" + key + "' is missing or not a string");
  return it->get<std::string>();
}

}  // namespace

std::vector<CheckpointTensor> checkpoint_tensors(int sh_degree) {
  const size_t K3 = size_t(3) * static_cast<size_t>(sh_coeff_count(sh_degree));
  return {{"means", 3},          {"quats", 4},
          {"log_scales", 3},     {"opacity_logits", 1},
          {"sh_coeffs", K3},     {"means_exp_avg", 3},
          {"means_exp_avg_sq", 3}, {"quats_exp_avg", 4},
          {"quats_exp_avg_sq", 4}, {"log_scales_exp_avg", 3},
          {"log_scales_exp_avg_sq", 3}, {"opacity_exp_avg", 1},
          {"opacity_exp_avg_sq", 1}, {"sh_exp_avg", K3},
          {"sh_exp_avg_sq", K3}, {"grad2d_sum", 1},
          {"grad2d_count", 1, true}, {"screen_size_max", 1}};
}

CheckpointFiles read_checkpoint_files(const std::string& dir, const std::string& fingerprint) {
  const std::string state_path = (fs::path(dir) / "state.json").string();
  std::ifstream in(state_path);
  if (!in) throw InputError("checkpoint " + dir + ": cannot open state.json");
  json state;
  try {
    in >> state;
  } catch (const json::exception& e) {
    throw InputError(state_path + ": malformed checkpoint state: " + e.what());
  }
  if (!state.is_object()) throw InputError(state_path + ": malformed checkpoint state: not a JSON object");
  if (state.value("format", json()) != json("gsscale-checkpoint"))
    throw InputError(state_path + ": not a gsscale checkpoint (no \"format\": \"gsscale-checkpoint\")");
  const auto version = state.find("version");
  if (version == state.end() || *version != json(kCheckpointFormatVersion))
    throw InputError(state_path + ": checkpoint format version " + (version == state.end() ? "missing" : version->dump()) +
                     ", this gsscale reads version " + std::to_string(kCheckpointFormatVersion));

  CheckpointFiles c;
  c.info.dataset_fingerprint = string_field(state, "dataset", state_path);
  if (c.info.dataset_fingerprint != fingerprint)
    throw InputError("checkpoint " + dir + " was made from another dataset (" + c.info.dataset_fingerprint +
                     "), not this one (" + fingerprint + ")");
  c.info.step = static_cast<int>(integer_field(state, "step", 0, std::numeric_limits<int>::max(), state_path));
  c.sh_degree = static_cast<int>(integer_field(state, "sh_degree", 0, 3, state_path));
  // The model's count is a uint32 on the device.
  c.gaussians = static_cast<size_t>(integer_field(state, "gaussians", 0, std::numeric_limits<uint32_t>::max(), state_path));
  const auto scale = state.find("scene_scale");
  if (scale == state.end() || !scale->is_number() || !std::isfinite(scale->get<double>()) ||
      !(scale->get<double>() > 0) || scale->get<double>() > std::numeric_limits<float>::max())
    throw InputError(state_path + ": field 'scene_scale' is missing or not a positive finite number");
  c.info.scene_scale = static_cast<float>(scale->get<double>());
  if (const auto splits = state.find("splits"); splits != state.end()) {
    // [{"view": v, "forced": b, "regions": [[x0, y0, x1, y1], ...]}, ...]; the trainer checks them against
    // the views' sizes.
    const std::string bad = state_path + ": field 'splits' is malformed";
    if (!splits->is_array() || splits->size() > (1u << 20)) throw InputError(bad + " (not an array of views)");
    for (const json& s : *splits) {
      if (!s.is_object()) throw InputError(bad + " (an entry is not an object)");
      CheckpointSplit split;
      split.view = static_cast<uint32_t>(integer_field(s, "view", 0, std::numeric_limits<int32_t>::max(), state_path));
      const auto forced = s.find("forced");
      if (forced == s.end() || !forced->is_boolean()) throw InputError(bad + " ('forced' is not true/false)");
      split.forced = forced->get<bool>();
      const auto regions = s.find("regions");
      if (regions == s.end() || !regions->is_array() || regions->size() < 2 || regions->size() > 65536)
        throw InputError(bad + " (a view needs 2 to 65536 regions)");
      for (const json& r : *regions) {
        if (!r.is_array() || r.size() != 4) throw InputError(bad + " (a region is not [x0, y0, x1, y1])");
        std::array<int, 4> v{};
        for (int k = 0; k < 4; ++k) {
          if (!r[k].is_number_integer() || r[k].get<int64_t>() < 0 || r[k].get<int64_t>() > (1 << 20))
            throw InputError(bad + " (a region corner is not an integer in 0..2^20)");
          v[k] = static_cast<int>(r[k].get<int64_t>());
        }
        if (v[0] >= v[2] || v[1] >= v[3]) throw InputError(bad + " (an empty region)");
        split.regions.push_back(v);
      }
      c.info.splits.push_back(std::move(split));
    }
  }

  const size_t n = c.gaussians;
  for (const CheckpointTensor& t : checkpoint_tensors(c.sh_degree)) {
    const std::string p = (fs::path(dir) / (t.name + ".npy")).string();
    NpyArray a = read_npy(p);
    const std::vector<size_t> shape = t.row == 1 ? std::vector<size_t>{n} : std::vector<size_t>{n, t.row};
    const char* dtype = t.integer ? "<i4" : "<f4";
    if (a.dtype != dtype || a.shape != shape) {
      std::string found;
      for (size_t d : a.shape) found += (found.empty() ? "" : ", ") + std::to_string(d);
      throw InputError(p + ": expected " + dtype + " with shape (" + std::to_string(n) +
                       (t.row == 1 ? "" : ", " + std::to_string(t.row)) + ") for " + std::to_string(n) +
                       " Gaussians, found " + a.dtype + " with shape (" + found + ")");
    }
    if (!t.integer)
      for (float v : a.to_float())
        if (!std::isfinite(v)) throw InputError(p + ": holds a NaN or infinite value");
    c.arrays.push_back(std::move(a));
  }
  return c;
}

}  // namespace gss
