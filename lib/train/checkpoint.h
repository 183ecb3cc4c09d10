// Training checkpoints: a folder holding every device tensor of the model as .npy (parameters, Adam
// moments, densification statistics) and state.json (format version, step, sizes, the dataset's
// fingerprint). Written as <dir>.tmp-<pid> and switched in whole, so a crash at any moment leaves either
// the previous checkpoint or the new one, never a mix. The file format and its reader: checkpoint_files.h.
#pragma once
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "train/checkpoint_files.h"
#include "train/model.h"

namespace gss {

// Throws gss::Error naming the file and the system's reason when a write fails (the previous checkpoint
// stays in place and the temporary folder is removed).
// A tensor of the checkpoint that lives in host memory (gsscale: the appearance and its moments): its
// float values [N * row] by name. Tensors whose scene buffer is empty are taken from here.
using HostTensorSource = std::function<std::vector<float>(const std::string& name)>;
void save_checkpoint(const std::string& dir, const TrainableScene& scene, const CheckpointInfo& info,
                     const HostTensorSource& host = {});

// The appearance tensors (opacity, SH and their moments): what gsscale mode keeps on the host.
bool is_appearance_tensor(const std::string& name);

// Throws gss::InputError naming the file when the checkpoint is from another format version, another
// dataset (fingerprint), or its arrays disagree in size (read_checkpoint_files), before touching the device.
// With `host`, the appearance tensors are not uploaded but handed over there (name -> float values),
// so the device never holds the whole model.
TrainableScene load_checkpoint(Context& ctx, const std::string& dir, const std::string& dataset_fingerprint,
                               CheckpointInfo& info, std::map<std::string, std::vector<float>>* host = nullptr);

}  // namespace gss
