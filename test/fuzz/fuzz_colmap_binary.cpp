// Fuzz target: gss::read_colmap_binary (lib/core/colmap.h) on the three files of a model, packed in one
// input as described in fuzz_common.h.
#include <cstddef>
#include <cstdint>

#include "core/colmap.h"
#include "fuzz_colmap.h"
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  gss::fuzz::write_colmap_container(data, size, ".bin");
  gss::fuzz::expect_only_gss_errors([&] { gss::fuzz::check_model(gss::read_colmap_binary(gss::fuzz::scratch_dir())); });
  return 0;
}
