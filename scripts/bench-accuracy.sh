#!/usr/bin/env bash
# Accuracy against time (issue 6): every shortcut gsscale offers, one knob at a time from a reference row,
# on the same captures, steps and seed. A benchmark, not a test (not in ctest); ~35 min on 2 cores.
#
#   scripts/bench-accuracy.sh [WORK_DIR]     (default: $GSS_BUILD_DIR/bench-accuracy)
#   env: GSS_BUILD_DIR (default build/), STEPS (statuette steps, default 800), ROOM_STEPS (default 800),
#        ROWS (a regular expression: only the rows whose "scene/name" matches), PLOT (default docs/accuracy.png)
#
# Scenes: the shared statuette capture at --downscale 4, and `gsscale-synth room` (24 views, 640x480,
# trained at --downscale 2). Every row: --iterations STEPS --seed 42 and a densification schedule that
# fits the short run (refine from step 100 to 60% of the steps, every 100; one more SH band every
# STEPS/8 steps, so degree 3 is active from 3/8 of the run on). Rows whose knob is an
# offload option run --offload gsscale and are compared with the gsscale reference; the others run the
# default (--offload none) and are compared with the plain reference. (The two references give the same
# bits: gsscale's offloading is exact.)
#
# Timing: PoCL specializes each kernel's work-group function on the launch size by default, and in
# gsscale the visible count changes with every view, so a run builds kernels in most steps (measured on
# the room capture: 0.2 it/s cold against 15 it/s with POCL_WORK_GROUP_SPECIALIZATION=0). The rows run
# with POCL_WORK_GROUP_SPECIALIZATION=0 (one generic work-group function per kernel, built once and cached)
# unless the environment sets it; ms/step is measured from train.csv's cumulative seconds over the steps
# after the last densification + 40 (model size fixed, every program built), i.e. the late part of the
# run, not its first steps.
# Output: WORK_DIR/results.csv, WORK_DIR/table.md (the table of docs/accuracy.md) and the Pareto plot
# (gnuplot, ms/step against test PSNR, one labelled point per row; per scene one panel for the rows at
# the scene's downscale and one for the downscale rows).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${GSS_BUILD_DIR:-$root/build}"
shared="${GSS_SHARED_DATA:-$root/../shared/data}"
work="${1:-$build/bench-accuracy}"
steps="${STEPS:-800}"
room_steps="${ROOM_STEPS:-800}"
only="${ROWS:-.}"
plot="${PLOT:-$root/docs/accuracy.png}"
start_s=$(date +%s)

cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build "$build" -j 2 --target gsscale-train gsscale-synth >/dev/null
export GSS_CACHE_DIR="${GSS_CACHE_DIR:-$build/kernel-cache}"
export POCL_WORK_GROUP_SPECIALIZATION="${POCL_WORK_GROUP_SPECIALIZATION:-0}"
train="$build/apps/gsscale-train"
mkdir -p "$work"

# Captures. ../shared is read-only and --downscale caches reduced images next to the originals.
if [ ! -d "$work/statuette" ]; then
  cp -r "$shared/colmap/statuette" "$work/statuette.tmp"
  chmod -R u+w "$work/statuette.tmp"
  mv "$work/statuette.tmp" "$work/statuette"
fi
[ -d "$work/room" ] || "$build/apps/gsscale-synth" room --out "$work/room" --views 24 --size 640x480 --seed 1 -q

schedule() {  # schedule STEPS -> densification and SH schedule that fit a run of STEPS
  echo "--refine-start-iter 100 --refine-every 100 --refine-stop-iter $(($1 * 6 / 10)) --sh-degree-interval $(($1 / 8))"
}

# Row table: scene | row name | compared with | environment | flags (beyond the scene's common flags).
# The last three rows of each scene measure the noise: the reference again (same bits: timing noise
# only) and with two other seeds (a different view order: the spread of PSNR a knob must beat).
rows() {
  local G="--offload gsscale"
  for scene in statuette room; do
    cat <<EOF
$scene|reference|reference||
$scene|gsscale reference|gsscale reference||$G
$scene|deferred approx|gsscale reference||$G --deferred approx
$scene|dense (--no-deferred)|gsscale reference||$G --no-deferred
$scene|host fp16|gsscale reference||$G --host-precision fp16
$scene|host bf16|gsscale reference||$G --host-precision bf16
$scene|split 0 (off)|gsscale reference||$G --split-threshold 0
$scene|split 0.2|gsscale reference||$G --split-threshold 0.2
$scene|split 0.5|gsscale reference||$G --split-threshold 0.5
$scene|SH degree 0|reference||--sh-degree 0
$scene|SH degree 1|reference||--sh-degree 1
$scene|SH degree 2|reference||--sh-degree 2
$scene|cap 3k|reference||--max-gaussians 3000
$scene|cap 6k|reference||--max-gaussians 6000
$scene|cap 12k|reference||--max-gaussians 12000
$scene|fp64 raster|reference|GSS_FP64=1|
$scene|fast-math|reference|GSS_FAST_MATH=1|
$scene|downscale x2 finer|reference||DS_FINER
$scene|downscale x2 coarser|reference||DS_COARSER
$scene|reference (rerun)|reference||
$scene|seed 43|reference||SEED=43
$scene|seed 44|reference||SEED=44
EOF
  done
}

scene_flags() {  # scene_flags SCENE DOWNSCALE -> data, downscale, steps, schedule
  case "$1" in
    statuette) echo "--data $work/statuette --downscale $2 --iterations $steps $(schedule "$steps")" ;;
    room) echo "--data $work/room --downscale $2 --iterations $room_steps $(schedule "$room_steps")" ;;
  esac
}
default_ds() { [ "$1" = statuette ] && echo 4 || echo 2; }

: >"$work/commands.txt"
results="$work/results.csv"
[ -f "$results" ] || echo "scene,row,compare,psnr,ssim,ms_step,timed_steps,peak_device,peak_host,gaussians,wall_s,command" >"$results"

run_row() {  # run_row SCENE NAME COMPARE ENV FLAGS
  local scene="$1" name="$2" compare="$3" env="$4" flags="$5"
  local ds
  ds=$(default_ds "$scene")
  local seed=42
  case "$flags" in
    DS_FINER) ds=$((ds / 2)); flags="" ;;
    DS_COARSER) ds=$((ds * 2)); flags="" ;;
    SEED=*) seed="${flags#SEED=}"; flags="" ;;
  esac
  local tag
  tag=$(echo "$scene-$name" | tr -c 'a-zA-Z0-9\n' '_')
  local cmd="$env gsscale-train $(scene_flags "$scene" "$ds" | sed "s|$work/||g") --seed $seed $flags --out OUT"
  echo "$scene | $name | ${cmd}" >>"$work/commands.txt"
  grep -q "^$scene,$name," "$results" && return 0  # done in an earlier, interrupted pass
  local t0 t1
  t0=$(date +%s)
  # shellcheck disable=SC2086
  env $env "$train" $(scene_flags "$scene" "$ds") --seed "$seed" $flags --out "$work/runs/$tag" \
    >"$work/runs/$tag.log" 2>&1 || { echo "row $scene/$name failed, see $work/runs/$tag.log" >&2; return 0; }
  t1=$(date +%s)
  local n
  [ "$scene" = statuette ] && n=$steps || n=$room_steps
  python3 - "$work/runs/$tag" "$scene" "$name" "$compare" "$((n * 6 / 10 + 40))" "$((t1 - t0))" "$cmd" \
    >>"$results" <<'PY'
import csv, json, sys
out, scene, name, compare, first, wall, cmd = sys.argv[1:]
first = int(first)
m = json.load(open(out + "/metrics.json"))
rows = list(csv.DictReader(open(out + "/train.csv")))
t = {int(r["step"]): float(r["seconds"]) for r in rows}
last = max(t)
ms = 1000 * (t[last] - t[first]) / (last - first)
print(f'{scene},{name},{compare},{m["psnr"]:.3f},{m["ssim"]:.4f},{ms:.1f},{last - first},'
      f'{m["peak_device_bytes"]},{m.get("peak_mapped_host_bytes", 0)},{m["num_gaussians"]},{wall},"{cmd}"')
PY
  tail -1 "$results"
}

mkdir -p "$work/runs"
while IFS='|' read -r scene name compare env flags; do
  [[ "$scene/$name" =~ $only ]] || continue
  run_row "$scene" "$name" "$compare" "$env" "$flags"
done < <(rows)

# Table (markdown) and plot.
python3 - "$results" "$work" <<'PY'
import csv, sys
res, work = sys.argv[1:]
rows = list(csv.DictReader(open(res)))
scenes = list(dict.fromkeys(r["scene"] for r in rows))
rows.sort(key=lambda r: scenes.index(r["scene"]))  # stable: each scene's rows in run order
by = {(r["scene"], r["row"]): r for r in rows}
mib = lambda b: f"{int(b) / 2**20:.1f}"
out = ["| scene | row | test PSNR | SSIM | ms/step | peak device MiB | host MiB | Gaussians | vs | ΔPSNR | Δms/step |",
       "|---|---|---:|---:|---:|---:|---:|---:|---|---:|---:|"]
dat = {}
for r in rows:
    ref = by.get((r["scene"], r["compare"]), r)
    dp = float(r["psnr"]) - float(ref["psnr"])
    dt = float(r["ms_step"]) / float(ref["ms_step"])
    same = ref is r
    out.append(f'| {r["scene"]} | {r["row"]} | {float(r["psnr"]):.2f} | {float(r["ssim"]):.4f} | {float(r["ms_step"]):.0f} | '
               f'{mib(r["peak_device"])} | {mib(r["peak_host"])} | {r["gaussians"]} | {"—" if same else r["compare"]} | '
               f'{"" if same else f"{dp:+.2f}"} | {"" if same else f"×{dt:.2f}"} |')
    # Panels: downscale rows apart (their test images differ, so their PSNR is not comparable);
    # colour: 1 = --offload none rows, 2 = gsscale rows, 3 = noise rows (rerun, other seeds).
    colour = 3 if r["row"].startswith(("seed", "reference (rerun)")) else 2 if r["compare"] == "gsscale reference" else 1
    panel = r["scene"] + "-downscale"
    dat.setdefault(panel if r["row"].startswith("downscale") else r["scene"], []).append(
        f'{r["ms_step"]} {r["psnr"]} "{r["row"]}" {colour}')
    if r["row"] == "reference":
        dat.setdefault(panel, []).append(f'{r["ms_step"]} {r["psnr"]} "{r["row"]}" 1')
open(work + "/table.md", "w").write("\n".join(out) + "\n")
for s, lines in dat.items():
    open(f"{work}/{s}.dat", "w").write("\n".join(lines) + "\n")
print("\n".join(out))
PY

if command -v gnuplot >/dev/null; then
  gnuplot <<EOF || echo "gnuplot failed" >&2
set terminal pngcairo size 1600,1100 font ",9"
set output "$plot"
set multiplot layout 2,2 title "gsscale accuracy vs time: test PSNR against ms/step, $steps steps, seed 42 (2-core PoCL CPU device, shared and loaded machine: ms/step noise about 25%)"
set xlabel "ms/step (log)"
set ylabel "test PSNR (dB)"
set logscale x
set grid
set key off
set palette defined (1 "#1f77b4", 2 "#d62728", 3 "#999999")
unset colorbox
set cbrange [1:3]
pl(f) = sprintf("plot '%s' using 1:2:4 with points pt 7 ps 1.3 palette, '' using 1:2:3 with labels offset 0.5,0.45 left font ',8' rotate by 25", f)
set title "statuette --downscale 4 (blue: --offload none rows, red: gsscale rows, grey: rerun / other seeds)"
eval pl("$work/statuette.dat")
set title "gsscale-synth room 640x480, --downscale 2 (colours as left)"
eval pl("$work/room.dat")
set title "statuette: --downscale 2 / 4 (reference) / 8 (PSNR against differently sized test images)"
eval pl("$work/statuette-downscale.dat")
set title "room: --downscale 1 / 2 (reference) / 4 (PSNR against differently sized test images)"
eval pl("$work/room-downscale.dat")
unset multiplot
EOF
  echo "plot: $plot"
else
  echo "gnuplot not found (scripts/setup.sh installs gnuplot-nox): no plot" >&2
fi
echo "bench-accuracy: $(( $(date +%s) - start_s )) s on $(nproc) cores; results in $work"
