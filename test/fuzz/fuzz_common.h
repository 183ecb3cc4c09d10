// Shared pieces of the fuzz drivers (libFuzzer targets, and the same targets as plain corpus replayers
// for ctest when GSS_FUZZ is off).
//
// The readers take paths, so each input is written to files in a private scratch folder (in /dev/shm
// when it exists, so no disk I/O) and read back through the public API: what is fuzzed is exactly what
// users run. Only gss::Error (InputError included) is an expected outcome; any other exception aborts,
// which libFuzzer reports as a crash, as it does sanitizer reports, signals and timeouts.
//
// COLMAP inputs hold the three files of a model in one buffer:
//   u32 LE cameras_len | u32 LE images_len | cameras bytes | images bytes | points3D bytes (the rest)
// Lengths that overrun the buffer are clamped, so every input decodes to some model.
#pragma once
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "gsscale/errors.h"

namespace gss::fuzz {

// The scratch folder of this process (created on first use, removed at exit).
const std::string& scratch_dir();

// Writes data[0, size) to scratch_dir()/name and returns the path; aborts on I/O failure.
std::string write_scratch(const std::string& name, const uint8_t* data, size_t size);

// Writes the three COLMAP files cameras<ext>, images<ext>, points3D<ext> from a container input.
void write_colmap_container(const uint8_t* data, size_t size, const char* ext);

// A violated invariant on a successfully read value: a finding.
[[noreturn]] inline void finding(const char* what) {
  std::fprintf(stderr, "fuzz finding: %s\n", what);
  std::abort();
}

// Runs body(); gss::Error is the expected rejection, anything else is a finding.
template <typename F>
void expect_only_gss_errors(F&& body) {
  try {
    body();
  } catch (const gss::Error&) {
    // A clean rejection: the contract for malformed input.
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fuzz finding: unexpected exception (not gss::Error): %s\n", e.what());
    std::abort();
  } catch (...) {
    finding("unexpected non-std exception");
  }
}

}  // namespace gss::fuzz
