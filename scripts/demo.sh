#!/usr/bin/env bash
# Installs what is missing, builds gsscale-render (Release) and renders a 24-frame turntable of a
# procedural 5000-Gaussian SH-coloured torus at 480x320 into out/demo/. Needs no data files.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${GSS_BUILD_DIR:-$root/build}"
out="$root/out/demo"

"$root/scripts/setup.sh"
# Same configuration as scripts/test.sh, so the two share one build tree; only the renderer is built.
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j 2 --target gsscale-render
# Kernel binaries cached inside the build tree, as scripts/test.sh does.
export GSS_CACHE_DIR="${GSS_CACHE_DIR:-$build/kernel-cache}"

"$build/apps/gsscale-render" --torus 5000 --orbit 24 --width 480 --height 320 --out "$out"
echo "demo: turntable PNGs in $out (frame_000.png .. frame_023.png)"
