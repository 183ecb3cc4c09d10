// Fuzz target: gss::read_checkpoint_files (lib/train/checkpoint_files.h), the checked file side of
// load_checkpoint, which needs no device.
//
// Input: the checkpoint folder as a sequence of records, one per file in the fixed order state.json, then
// checkpoint_tensors(3)'s arrays (the names do not depend on the SH degree):
//   u32 LE length | that many bytes   (a length past the end is clamped; files after the end are absent)
// so truncated, missing and corrupted files are all reachable. The seeds (corpus/checkpoint/) carry the
// dataset fingerprint below.
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "fuzz_common.h"
#include "train/checkpoint_files.h"

namespace {

constexpr const char* kSeedFingerprint = "fuzz seed";

std::vector<std::string> file_names() {
  std::vector<std::string> names = {"state.json"};
  for (const gss::CheckpointTensor& t : gss::checkpoint_tensors(3)) names.push_back(t.name + ".npy");
  return names;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::vector<std::string> names = file_names();
  size_t pos = 0;
  for (const std::string& name : names) {
    const std::string path = gss::fuzz::scratch_dir() + "/" + name;
    if (pos >= size) {
      std::remove(path.c_str());  // absent: the previous input's file must not linger
      continue;
    }
    uint32_t len = 0;
    for (int b = 0; b < 4 && pos < size; ++b) len |= static_cast<uint32_t>(data[pos++]) << (8 * b);
    const size_t n = std::min<size_t>(len, size - pos);
    gss::fuzz::write_scratch(name, data + pos, n);
    pos += n;
  }
  gss::fuzz::expect_only_gss_errors([&] {
    const gss::CheckpointFiles c = gss::read_checkpoint_files(gss::fuzz::scratch_dir(), kSeedFingerprint);
    if (c.sh_degree < 0 || c.sh_degree > 3) gss::fuzz::finding("SH degree outside 0..3");
    if (c.info.step < 0) gss::fuzz::finding("negative step");
    if (!std::isfinite(c.info.scene_scale) || !(c.info.scene_scale > 0)) gss::fuzz::finding("bad scene scale");
    if (c.info.dataset_fingerprint != kSeedFingerprint) gss::fuzz::finding("accepted another dataset");
    const std::vector<gss::CheckpointTensor> tensors = gss::checkpoint_tensors(c.sh_degree);
    if (c.arrays.size() != tensors.size()) gss::fuzz::finding("array count disagrees with the tensor list");
    for (size_t i = 0; i < tensors.size(); ++i) {
      const gss::NpyArray& a = c.arrays[i];
      const size_t elem = 4;
      if (a.count() != c.gaussians * tensors[i].row || a.bytes.size() != a.count() * elem)
        gss::fuzz::finding("array size disagrees with the Gaussian count");
      if (!tensors[i].integer)
        for (float v : a.to_float())
          if (!std::isfinite(v)) gss::fuzz::finding("accepted a non-finite value");
    }
  });
  return 0;
}
