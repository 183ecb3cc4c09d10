#!/usr/bin/env bash
# Installs what is missing, builds (Release) and runs the whole test suite on the OpenCL device
# (PoCL's CPU device on a machine without a GPU). Usage: scripts/test.sh [ctest arguments...]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${GSS_BUILD_DIR:-$root/build}"

"$root/scripts/setup.sh"
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j 2
# Kernel binaries cached inside the build tree keep test runs independent of the user's cache.
export GSS_CACHE_DIR="${GSS_CACHE_DIR:-$build/kernel-cache}"
ctest --test-dir "$build" --output-on-failure -j 2 "$@"
