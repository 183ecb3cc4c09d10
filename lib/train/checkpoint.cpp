#include "train/checkpoint.h"

#include <nlohmann/json.hpp>
#include <fcntl.h>  // renameat2, RENAME_EXCHANGE (glibc >= 2.28)
#include <stdio.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "gsscale/errors.h"
#include "core/npy.h"

namespace gss {
namespace {

namespace fs = std::filesystem;

// The device buffers behind checkpoint_tensors(), in the same order.
std::vector<Buffer*> tensor_buffers(TrainableScene& s) {
  return {&s.params.means,           &s.params.quats,           &s.params.log_scales,
          &s.params.opacity_logits,  &s.params.sh_coeffs,       &s.means_adam.exp_avg,
          &s.means_adam.exp_avg_sq,  &s.quats_adam.exp_avg,     &s.quats_adam.exp_avg_sq,
          &s.log_scales_adam.exp_avg, &s.log_scales_adam.exp_avg_sq, &s.opacity_adam.exp_avg,
          &s.opacity_adam.exp_avg_sq, &s.sh_adam.exp_avg,       &s.sh_adam.exp_avg_sq,
          &s.grad2d_sum,             &s.grad2d_count,           &s.screen_size_max};
}

void write_folder(const fs::path& tmp, TrainableScene& scene, const CheckpointInfo& info,
                  const HostTensorSource& host) {
  fs::create_directories(tmp);
  const size_t n = scene.size();
  const std::vector<CheckpointTensor> tensors = checkpoint_tensors(scene.params.sh_degree);
  const std::vector<Buffer*> buffers = tensor_buffers(scene);
  for (size_t i = 0; i < tensors.size(); ++i) {
    const CheckpointTensor& t = tensors[i];
    const std::vector<size_t> shape = t.row == 1 ? std::vector<size_t>{n} : std::vector<size_t>{n, t.row};
    const std::string path = (tmp / (t.name + ".npy")).string();
    if (t.integer) {
      write_npy(path, shape, buffers[i]->download<int32_t>(n * t.row).data());
    } else if (buffers[i]->bytes() == 0 && n > 0 && host) {
      const std::vector<float> values = host(t.name);
      if (values.size() != n * t.row)
        throw Error("checkpoint: host tensor " + t.name + " has " + std::to_string(values.size()) + " values, need " +
                    std::to_string(n * t.row));
      write_npy(path, shape, values.data());
    } else {
      write_npy(path, shape, buffers[i]->download<float>(n * t.row).data());
    }
  }
  nlohmann::json state = {{"format", "gsscale-checkpoint"},
                          {"version", kCheckpointFormatVersion},
                          {"step", info.step},
                          {"gaussians", n},
                          {"sh_degree", scene.params.sh_degree},
                          {"scene_scale", info.scene_scale},
                          {"dataset", info.dataset_fingerprint}};
  if (!info.splits.empty()) {
    nlohmann::json splits = nlohmann::json::array();
    for (const CheckpointSplit& s : info.splits)
      splits.push_back({{"view", s.view}, {"forced", s.forced}, {"regions", s.regions}});
    state["splits"] = std::move(splits);
  }
  const fs::path state_path = tmp / "state.json";
  std::ofstream out(state_path);
  out << state.dump(2) << "\n";
  out.close();
  if (!out) throw Error("cannot write checkpoint state " + state_path.string() + ": " + std::strerror(errno));
}

}  // namespace

bool is_appearance_tensor(const std::string& name) {
  return name.rfind("opacity", 0) == 0 || name.rfind("sh_", 0) == 0;
}

void save_checkpoint(const std::string& dir, const TrainableScene& scene_in, const CheckpointInfo& info,
                     const HostTensorSource& host) {
  TrainableScene& scene = const_cast<TrainableScene&>(scene_in);  // only read below
  const fs::path final_dir(dir);
  const fs::path tmp = final_dir.string() + ".tmp-" + std::to_string(::getpid());
  std::error_code ec;
  // Folders a killed run left half-written (one writer per output folder, so none is in use).
  const std::string stale_prefix = final_dir.filename().string() + ".tmp-";
  for (const auto& e : fs::directory_iterator(final_dir.parent_path().empty() ? "." : final_dir.parent_path(), ec))
    if (e.path().filename().string().rfind(stale_prefix, 0) == 0) fs::remove_all(e.path(), ec);
  try {
    write_folder(tmp, scene, info, host);
  } catch (...) {
    fs::remove_all(tmp, ec);  // a failed write (disk full) leaves the previous checkpoint and nothing else
    throw;
  }
  // Switch the folder in with one atomic exchange, so at every moment `dir` is a complete checkpoint
  // (the previous one until the exchange, the new one after). Without a previous one, a plain rename.
  if (::renameat2(AT_FDCWD, tmp.c_str(), AT_FDCWD, final_dir.c_str(), RENAME_EXCHANGE) == 0) {
    fs::remove_all(tmp, ec);  // now the previous checkpoint
    return;
  }
  if (errno != ENOENT) {
    // A file system without RENAME_EXCHANGE: move the old folder aside first (a crash between the two
    // renames leaves it as <dir>.old-<pid>).
    const fs::path old = final_dir.string() + ".old-" + std::to_string(::getpid());
    fs::rename(final_dir, old, ec);
    fs::rename(tmp, final_dir);
    fs::remove_all(old, ec);
    return;
  }
  fs::rename(tmp, final_dir);
}

TrainableScene load_checkpoint(Context& ctx, const std::string& dir, const std::string& fingerprint,
                               CheckpointInfo& info, std::map<std::string, std::vector<float>>* host) {
  CheckpointFiles files = read_checkpoint_files(dir, fingerprint);
  const std::vector<CheckpointTensor> tensors = checkpoint_tensors(files.sh_degree);
  GaussianSet empty;
  empty.sh_degree = files.sh_degree;
  empty.resize(0);
  TrainableScene scene = make_trainable_scene(ctx, empty);
  const std::vector<Buffer*> buffers = tensor_buffers(scene);
  for (size_t i = 0; i < buffers.size(); ++i) {
    const NpyArray& a = files.arrays[i];
    if (host && is_appearance_tensor(tensors[i].name)) {
      (*host)[tensors[i].name] = a.to_float();
      *buffers[i] = Buffer();
      continue;
    }
    *buffers[i] = Buffer(ctx, buffers[i]->owner(), a.bytes.size());
    buffers[i]->write(a.bytes.data(), a.bytes.size());
  }
  scene.params.n = static_cast<uint32_t>(files.gaussians);
  info = files.info;
  return scene;
}

}  // namespace gss
