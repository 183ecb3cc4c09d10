#!/usr/bin/env bash
# Installs what is missing, builds (Release) and runs the whole test suite on the OpenCL device
# (PoCL's CPU device on a machine without a GPU). Usage: scripts/test.sh [--sanitize] [ctest arguments...]
#   --sanitize  build in build-sanitize/ with AddressSanitizer + UndefinedBehaviorSanitizer
#               (-DGSS_SANITIZE=ON, RelWithDebInfo) and run the suite there; any sanitizer report fails
#               the test it happens in. Suppressions for PoCL/driver code: test/sanitizer/.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

sanitize=0
if [ "${1:-}" = "--sanitize" ]; then
  sanitize=1
  shift
fi

"$root/scripts/setup.sh"
if [ "$sanitize" = 1 ]; then
  build="${GSS_SANITIZE_BUILD_DIR:-$root/build-sanitize}"
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DGSS_SANITIZE=ON >/dev/null
  supp="$root/test/sanitizer"
  # detect_leaks stays on; only the suppressions listed (and explained) in lsan.supp are tolerated.
  export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:strict_string_checks=1:check_initialization_order=1:detect_stack_use_after_return=0}"
  export LSAN_OPTIONS="${LSAN_OPTIONS:-suppressions=$supp/lsan.supp:print_suppressions=0}"
  export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1:suppressions=$supp/ubsan.supp}"
else
  build="${GSS_BUILD_DIR:-$root/build}"
  cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
fi
cmake --build "$build" -j 2
# Kernel binaries cached inside the build tree keep test runs independent of the user's cache.
export GSS_CACHE_DIR="${GSS_CACHE_DIR:-$build/kernel-cache}"
retry=()
# Under the sanitizers a failed test runs once more: LeakSanitizer's own tracer once crashed (signal 11)
# stopping PoCL's threads at exit, after every assertion had passed (docs/reliability.md). A sanitizer
# report or a failed assertion repeats and still fails.
if [ "$sanitize" = 1 ]; then retry=(--repeat until-pass:2); fi
ctest --test-dir "$build" --output-on-failure -j 2 "${retry[@]}" "$@"
