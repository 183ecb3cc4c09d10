#!/usr/bin/env bash
# Training quality and speed on the shared statuette capture (a benchmark, not a test; ~30-60 min on 2 cores):
#   1. --downscale 4, 7000 steps, default recipe: test PSNR/SSIM, wall time, s/step, peak device bytes, Gaussians.
#   2. the peer comparison: --downscale 2, 300 steps, densification off (1443 Gaussians throughout), s/step after
#      a 50-step warm-up (OpenSplat 1.1.5 on a CPU like this one: 0.183 s/step; 0.048 at --downscale 4).
# Prints a markdown table for docs/benchmarks.md. Usage: scripts/bench-train.sh [STEPS_FOR_RUN_1]
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${GSS_BUILD_DIR:-$root/build}"
shared="${GSS_SHARED_DATA:-$root/../shared/data}"
steps="${1:-7000}"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT

cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j 2 --target gsscale-train
export GSS_CACHE_DIR="${GSS_CACHE_DIR:-$build/kernel-cache}"
# ../shared is read-only and --downscale caches reduced images next to the originals.
cp -r "$shared/colmap/statuette" "$work/statuette"
chmod -R u+w "$work/statuette"
train="$build/apps/gsscale-train"

summary() {  # summary NAME OUT_DIR WARMUP
  python3 - "$1" "$2" "$3" <<'PY'
import csv, json, sys
name, out, warm = sys.argv[1], sys.argv[2], int(sys.argv[3])
rows = list(csv.DictReader(open(out + "/train.csv")))
m = json.load(open(out + "/metrics.json"))
t = [float(r["seconds"]) for r in rows]
per_step = (t[-1] - t[warm - 1]) / (len(t) - warm) if len(t) > warm else float("nan")
print(f"| {name} | {m['steps']} | {m['psnr']:.2f} | {m['ssim']:.4f} | {m['num_gaussians']} | "
      f"{m['wall_s']:.0f} | {per_step:.4f} | {m['peak_device_bytes'] / 2**20:.1f} |")
PY
}

"$train" --data "$work/statuette" --out "$work/ds4" --downscale 4 --iterations "$steps" 2>"$work/ds4.log"
"$train" --data "$work/statuette" --out "$work/peer" --downscale 2 --iterations 300 --refine-start-iter 100000 \
  2>"$work/peer.log"
"$train" --data "$work/statuette" --out "$work/peer4" --downscale 4 --iterations 300 --refine-start-iter 100000 \
  2>"$work/peer4.log"

echo "| run | steps | test PSNR | SSIM | Gaussians | wall s | s/step | peak device MiB |"
echo "|---|---:|---:|---:|---:|---:|---:|---:|"
summary "statuette --downscale 4" "$work/ds4" 50
summary "peer: --downscale 2, no densification" "$work/peer" 50
summary "peer: --downscale 4, no densification" "$work/peer4" 50
