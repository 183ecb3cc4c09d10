#!/usr/bin/env bash
# Novel-view quality on standard and synthetic data, one run per row (a benchmark, not a test: about
# an hour on 2 cores: lego 33 min, statuette 20, the demo rows 2-3 each; docs/quality.md holds the results and their discussion):
#   lego       NeRF-synthetic lego at 400x400 (--downscale 2), 7000 steps, all 200 test views
#   statuette  the shared COLMAP capture at 1/4 size, 7000 steps, its 3 held-out views
#   demo       the demo's synthetic object (48 views, 256x192), 3000 steps, its 6 held-out views and 40
#              novel views from another camera ring of the same scene (320x240); with the default
#              schedule (fitted to 3000 steps) and with the 30000-step recipe's schedule unchanged
# Prints a markdown table (test PSNR / SSIM / LPIPS means, the worst view, Gaussians, wall time, s/step)
# and leaves each run in OUT/<row>/ (metrics.json, eval/ side-by-side images).
# Usage: scripts/bench-quality.sh OUT [ROW...]   (rows: lego statuette demo demo-recipe; default all)
# Needs ../shared/data (GSS_SHARED_DATA) for lego and statuette; extra gsscale-train flags: GSS_QUALITY_FLAGS.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${GSS_BUILD_DIR:-$root/build}"
shared="${GSS_SHARED_DATA:-$root/../shared/data}"
out="${1:?usage: scripts/bench-quality.sh OUT [ROW...]}"
shift
rows=("$@")
[ ${#rows[@]} -eq 0 ] && rows=(lego statuette demo demo-recipe)
extra=(${GSS_QUALITY_FLAGS:-})

"$root/scripts/setup.sh"
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j 2 --target gsscale-train gsscale-synth
export GSS_CACHE_DIR="${GSS_CACHE_DIR:-$build/kernel-cache}"
train="$build/apps/gsscale-train"
synth="$build/apps/gsscale-synth"
mkdir -p "$out"

summary() {  # summary ROW OUT_DIR [NOVEL_METRICS]
  python3 - "$@" <<'PY'
import csv, json, sys
row, run = sys.argv[1], sys.argv[2]
m = json.load(open(run + "/metrics.json"))
t = [float(r["seconds"]) for r in csv.DictReader(open(run + "/train.csv"))]
lp = lambda v: "-" if v is None else f"{v:.4f}"
def scores(m):
    w = m["worst_view"]
    return f"{m['psnr']:.2f} / {m['ssim']:.4f} / {lp(m['lpips'])} | {w['psnr']:.2f} ({w['name']})"
line = f"| {row} | {m['steps']} | {scores(m)} | "
line += (scores(json.load(open(sys.argv[3]))) if len(sys.argv) > 3 else "- | -") + " | "
line += f"{m['num_gaussians']} | {m['wall_s']:.0f} | {t[-1] / len(t):.3f} |"
print(line)
PY
}

run_demo() {  # run_demo ROW [SCHEDULE FLAGS...]
  local row="$1"
  shift
  if [ ! -d "$out/object" ]; then
    "$synth" object --out "$out/object" --views 48 --size 256x192 --seed 1 --effects=-sky --force >/dev/null 2>&1
    "$synth" object --out "$out/object-novel" --views 40 --size 320x240 --seed 1 --effects=-sky --force >/dev/null 2>&1
  fi
  local bg
  bg="$(sed -n '/"background"/,/]/p' "$out/object/scene.json" | tr -d ' \n' | sed 's/.*\[\(.*\)\].*/\1/')"
  "$train" --data "$out/object" --out "$out/$row" --iterations 3000 --background "$bg" --save-eval-images \
    "${extra[@]}" "$@" 2>"$out/$row.log"
  "$train" --data "$out/object-novel" --out "$out/$row/novel" --test-every 1 --background "$bg" \
    --eval-ply "$out/$row/point_cloud.ply" --save-eval-images >/dev/null 2>>"$out/$row.log"
}

for row in "${rows[@]}"; do
  case "$row" in
    lego)
      "$train" --data "$shared/nerf_synthetic/lego" --downscale 2 --out "$out/lego" --iterations 7000 \
        --save-eval-images "${extra[@]}" 2>"$out/lego.log" ;;
    statuette)
      "$train" --data "$shared/colmap/statuette" --downscale 4 --out "$out/statuette" --iterations 7000 \
        --save-eval-images "${extra[@]}" 2>"$out/statuette.log" ;;
    demo) run_demo demo ;;
    demo-recipe)
      run_demo demo-recipe --refine-start-iter 500 --refine-stop-iter 15000 --refine-every 100 --reset-every 3000 \
        --sh-degree-interval 1000 ;;
    *) echo "bench-quality: unknown row '$row' (lego statuette demo demo-recipe)" >&2; exit 2 ;;
  esac
done

echo "| row | steps | test PSNR / SSIM / LPIPS | worst test view (dB) | novel views PSNR / SSIM / LPIPS | worst novel (dB) | Gaussians | wall s | s/step |"
echo "|---|---:|---|---|---|---|---:|---:|---:|"
for row in "${rows[@]}"; do
  if [ -f "$out/$row/novel/metrics.json" ]; then summary "$row" "$out/$row" "$out/$row/novel/metrics.json"
  else summary "$row" "$out/$row"; fi
done
