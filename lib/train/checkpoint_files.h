// The file side of a training checkpoint (see checkpoint.h): the folder's layout and a reader that checks
// every file and returns host arrays. Needs no OpenCL device, so the fuzz target drives it directly.
#pragma once
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "core/npy.h"

namespace gss {

constexpr int kCheckpointFormatVersion = 2;  // 2: screen_size_max added

// A training view that the run renders in parts (image splitting), so a resumed run splits it the same way.
struct CheckpointSplit {
  uint32_t view = 0;
  bool forced = false;                      // split for the device budget
  std::vector<std::array<int, 4>> regions;  // x0, y0, x1, y1
};

struct CheckpointInfo {
  int step = 0;
  float scene_scale = 1.f;
  std::string dataset_fingerprint;
  std::vector<CheckpointSplit> splits;  // state.json "splits", optional
};

// One per-Gaussian array of the checkpoint, stored as <name>.npy with shape [n] (row 1) or [n, row].
struct CheckpointTensor {
  std::string name;
  size_t row = 1;         // values per Gaussian
  bool integer = false;   // int32 (uint32 counts); float32 otherwise
};

// The arrays of a checkpoint at this SH degree, in the order save_checkpoint writes them.
std::vector<CheckpointTensor> checkpoint_tensors(int sh_degree);

struct CheckpointFiles {
  CheckpointInfo info;
  size_t gaussians = 0;
  int sh_degree = 0;
  std::vector<NpyArray> arrays;  // one per checkpoint_tensors(sh_degree), little-endian <f4 / <i4
};

// Reads and checks dir/state.json and every array. Throws gss::InputError naming the file when the folder
// is not a checkpoint, is from another format version or another dataset (fingerprint), a field is
// missing or out of range, an array is missing, truncated, of the wrong dtype or shape, or holds a NaN or
// infinite value. Memory is bounded by the files' sizes (read_npy checks the length first).
CheckpointFiles read_checkpoint_files(const std::string& dir, const std::string& dataset_fingerprint);

}  // namespace gss
