// Fuzz target: gss::read_npy (lib/core/npy.h) on one file, then every conversion of what it returns.
#include <cstddef>
#include <cstdint>

#include "core/npy.h"
#include "fuzz_common.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = gss::fuzz::write_scratch("input.npy", data, size);
  gss::fuzz::expect_only_gss_errors([&] {
    const gss::NpyArray a = gss::read_npy(path);
    const size_t n = a.count();
    if (n == 0 ? !a.bytes.empty() : a.bytes.size() % n != 0) gss::fuzz::finding("byte count is not count x size");
    if (a.bytes.size() > size) gss::fuzz::finding("more bytes than the file holds");
    // Conversions may reject a dtype (InputError); when they succeed they hold one value per element.
    gss::fuzz::expect_only_gss_errors([&] {
      if (a.to_double().size() != n) gss::fuzz::finding("to_double size");
    });
    gss::fuzz::expect_only_gss_errors([&] {
      if (a.to_float().size() != n) gss::fuzz::finding("to_float size");
    });
    gss::fuzz::expect_only_gss_errors([&] {
      if (a.to_int64().size() != n) gss::fuzz::finding("to_int64 size");
    });
  });
  return 0;
}
