#!/usr/bin/env bash
# The main job on the built-in scene, from a fresh clone: installs what is missing, builds, generates the
# synthetic `object` capture with gsscale-synth, trains it with gsscale-train and writes demo-out/:
#   point_cloud.ply, metrics.json (PSNR/SSIM on held-out views), train.csv, side_by_side.png
#   (ground truth | render | error of a test view), training.png (loss and PSNR against steps) and
#   turntable/ (frames of the trained model). Needs no data files.
# GSS_DEMO_STEPS (default 3000) and GSS_DEMO_SIZE (default 256x192) change the run.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${GSS_BUILD_DIR:-$root/build}"
out="$root/demo-out"
steps="${GSS_DEMO_STEPS:-3000}"
size="${GSS_DEMO_SIZE:-256x192}"

say() { printf '\n== %s\n' "$*"; }

say "1/5 installing what is missing and building (Release)"
"$root/scripts/setup.sh"
# Same configuration as scripts/test.sh, so the two share one build tree.
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j 2 --target gsscale-synth gsscale-train gsscale-render
export GSS_CACHE_DIR="${GSS_CACHE_DIR:-$build/kernel-cache}"

say "2/5 generating the synthetic object capture ($size, 48 views)"
mkdir -p "$out"
# Without the sky effect every pixel that sees nothing holds one grey, which scene.json records; the trainer
# composites over that same grey. A background at infinity seen from all around cannot be painted by
# Gaussians without floaters, and a wrong background colour makes them paint it (docs/quality.md).
"$build/apps/gsscale-synth" object --out "$out/capture" --views 48 --size "$size" --seed 1 --effects=-sky --force
background="$(sed -n '/"background"/,/]/p' "$out/capture/scene.json" | tr -d ' \n' | sed 's/.*\[\(.*\)\].*/\1/')"

say "3/5 training $steps steps (every 8th view held out) over the background $background"
rm -rf "$out/checkpoint" "$out/eval" "$out/ply"
"$build/apps/gsscale-train" --data "$out/capture" --out "$out" --iterations "$steps" --save-eval-images \
  --background "$background"

say "4/5 side-by-side image and training plot"
first_eval="$(ls "$out/eval"/*.png | head -n 1)"
cp "$first_eval" "$out/side_by_side.png"
gnuplot <<GNUPLOT
set terminal pngcairo size 900,420 font "sans,10"
set output "$out/training.png"
set datafile separator ","
set key autotitle columnhead
set multiplot layout 1,2 title "gsscale-train on the synthetic object scene"
set xlabel "step"
set ylabel "loss"
set logscale y
plot "$out/train.csv" using 1:2 with lines lc rgb "#1f77b4" title "loss (L1 + SSIM)"
unset logscale y
set ylabel "PSNR (dB) of the training view"
plot "$out/train.csv" using 1:3 with dots lc rgb "#ff7f0e" title "PSNR"
unset multiplot
GNUPLOT

say "5/5 turntable of the trained model"
# Along the capture's own camera ring (its distance and elevation), over the same background.
rm -rf "$out/turntable"
"$build/apps/gsscale-render" --ply "$out/point_cloud.ply" --orbit 24 --orbit-from "$out/capture" --width 320 \
  --height 240 --background "$background" --out "$out/turntable"

python3 - "$out/metrics.json" <<'PY' 2>/dev/null || cat "$out/metrics.json"
import json, sys
m = json.load(open(sys.argv[1]))
print(f"demo: test PSNR {m['psnr']:.2f} dB, SSIM {m['ssim']:.4f}, {m['num_gaussians']} Gaussians, "
      f"{m['steps']} steps in {m['wall_s']:.0f} s")
PY
echo "demo: outputs in $out (point_cloud.ply, metrics.json, side_by_side.png, training.png, turntable/)"
