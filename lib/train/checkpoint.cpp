#include "train/checkpoint.h"

#include <nlohmann/json.hpp>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "core/error.h"
#include "core/npy.h"

namespace gss {
namespace {

namespace fs = std::filesystem;
constexpr int kFormatVersion = 1;

struct Tensor {
  const char* name;
  size_t row;  // values per Gaussian
  Buffer* buffer;
  bool integer = false;  // uint32 counts, stored as int32
};

std::vector<Tensor> tensors(TrainableScene& s) {
  const size_t K3 = size_t(3) * s.params.K();
  return {{"means", 3, &s.params.means},
          {"quats", 4, &s.params.quats},
          {"log_scales", 3, &s.params.log_scales},
          {"opacity_logits", 1, &s.params.opacity_logits},
          {"sh_coeffs", K3, &s.params.sh_coeffs},
          {"means_exp_avg", 3, &s.means_adam.exp_avg},
          {"means_exp_avg_sq", 3, &s.means_adam.exp_avg_sq},
          {"quats_exp_avg", 4, &s.quats_adam.exp_avg},
          {"quats_exp_avg_sq", 4, &s.quats_adam.exp_avg_sq},
          {"log_scales_exp_avg", 3, &s.log_scales_adam.exp_avg},
          {"log_scales_exp_avg_sq", 3, &s.log_scales_adam.exp_avg_sq},
          {"opacity_exp_avg", 1, &s.opacity_adam.exp_avg},
          {"opacity_exp_avg_sq", 1, &s.opacity_adam.exp_avg_sq},
          {"sh_exp_avg", K3, &s.sh_adam.exp_avg},
          {"sh_exp_avg_sq", K3, &s.sh_adam.exp_avg_sq},
          {"grad2d_sum", 1, &s.grad2d_sum},
          {"grad2d_count", 1, &s.grad2d_count, true}};
}

}  // namespace

void save_checkpoint(const std::string& dir, const TrainableScene& scene_in, const CheckpointInfo& info) {
  TrainableScene& scene = const_cast<TrainableScene&>(scene_in);  // only read below
  const fs::path final_dir(dir);
  const fs::path tmp = final_dir.string() + ".tmp-" + std::to_string(::getpid());
  const fs::path old = final_dir.string() + ".old-" + std::to_string(::getpid());
  std::error_code ec;
  fs::remove_all(tmp, ec);
  fs::create_directories(tmp);
  const size_t n = scene.size();
  for (const Tensor& t : tensors(scene)) {
    const std::vector<size_t> shape = t.row == 1 ? std::vector<size_t>{n} : std::vector<size_t>{n, t.row};
    const std::string path = (tmp / (std::string(t.name) + ".npy")).string();
    if (t.integer)
      write_npy(path, shape, t.buffer->download<int32_t>(n * t.row).data());
    else
      write_npy(path, shape, t.buffer->download<float>(n * t.row).data());
  }
  nlohmann::json state = {{"format", "gsscale-checkpoint"},
                          {"version", kFormatVersion},
                          {"step", info.step},
                          {"gaussians", n},
                          {"sh_degree", scene.params.sh_degree},
                          {"scene_scale", info.scene_scale},
                          {"dataset", info.dataset_fingerprint}};
  {
    std::ofstream out(tmp / "state.json");
    out << state.dump(2) << "\n";
    out.flush();
    if (!out) throw Error("cannot write checkpoint state " + (tmp / "state.json").string() + " (disk full?)");
  }
  // Switch the folder in: the old checkpoint stays loadable until the new one is complete.
  if (fs::exists(final_dir)) fs::rename(final_dir, old);
  fs::rename(tmp, final_dir);
  fs::remove_all(old, ec);
}

TrainableScene load_checkpoint(Context& ctx, const std::string& dir, const std::string& fingerprint,
                               CheckpointInfo& info) {
  const fs::path state_path = fs::path(dir) / "state.json";
  std::ifstream in(state_path);
  if (!in) throw InputError("checkpoint " + dir + ": cannot open state.json");
  nlohmann::json state;
  size_t n = 0;
  int sh_degree = 0;
  try {
    in >> state;
    if (state.at("format").get<std::string>() != "gsscale-checkpoint")
      throw InputError(state_path.string() + ": not a gsscale checkpoint");
    const int version = state.at("version").get<int>();
    if (version != kFormatVersion)
      throw InputError(state_path.string() + ": checkpoint format version " + std::to_string(version) +
                       ", this gsscale reads version " + std::to_string(kFormatVersion));
    info.step = state.at("step").get<int>();
    info.scene_scale = state.at("scene_scale").get<float>();
    info.dataset_fingerprint = state.at("dataset").get<std::string>();
    n = state.at("gaussians").get<size_t>();
    sh_degree = state.at("sh_degree").get<int>();
  } catch (const nlohmann::json::exception& e) {
    throw InputError(state_path.string() + ": malformed checkpoint state: " + e.what());
  }
  if (info.dataset_fingerprint != fingerprint)
    throw InputError("checkpoint " + dir + " was made from another dataset (" + info.dataset_fingerprint +
                     "), not this one (" + fingerprint + ")");
  if (sh_degree < 0 || sh_degree > 3 || info.step < 0)
    throw InputError(state_path.string() + ": invalid sh_degree or step");

  GaussianSet empty;
  empty.sh_degree = sh_degree;
  empty.resize(0);
  TrainableScene scene = make_trainable_scene(ctx, empty);
  for (const Tensor& t : tensors(scene)) {
    const fs::path p = fs::path(dir) / (std::string(t.name) + ".npy");
    const NpyArray a = read_npy(p.string());
    if (a.dtype != (t.integer ? "<i4" : "<f4") || a.count() != n * t.row)
      throw InputError(p.string() + ": expected " + std::to_string(n * t.row) + (t.integer ? " int32" : " float32") +
                       " values for " + std::to_string(n) + " Gaussians, found " + std::to_string(a.count()) + " " +
                       a.dtype);
    if (!t.integer)
      for (float v : a.to_float())
        if (!std::isfinite(v)) throw InputError(p.string() + ": holds a NaN or infinite value");
    *t.buffer = Buffer(ctx, t.buffer->owner(), a.bytes.size());
    t.buffer->write(a.bytes.data(), a.bytes.size());
  }
  scene.params.n = static_cast<uint32_t>(n);
  return scene;
}

}  // namespace gss
