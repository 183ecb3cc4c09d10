#!/usr/bin/env bash
# End-to-end checks of the apps as users run them: exit codes, files written, error lines.
# Usage: test_apps.sh APPS_DIR SHARED_DATA_DIR
set -uo pipefail
apps="$1"
shared="$2"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
failures=0
passed=0

expect() {  # expect NAME EXPECTED_RC COMMAND... ; stdout+stderr in $tmp/out
  local name="$1" want="$2"
  shift 2
  "$@" >"$tmp/out" 2>&1
  local rc=$?
  if [ "$rc" -ne "$want" ]; then
    echo "FAIL: $name: exit $rc, expected $want"; sed 's/^/    /' "$tmp/out"; failures=$((failures + 1))
  else
    passed=$((passed + 1))
  fi
}
contains() {  # contains NAME TEXT: the last command's output contains TEXT
  if grep -qF -- "$2" "$tmp/out"; then passed=$((passed + 1)); else
    echo "FAIL: $1: output lacks '$2'"; sed 's/^/    /' "$tmp/out"; failures=$((failures + 1)); fi
}
exists() {
  if [ -s "$2" ]; then passed=$((passed + 1)); else echo "FAIL: $1: $2 missing or empty"; failures=$((failures + 1)); fi
}

expect "info" 0 "$apps/gsscale-info"
contains "info names the chosen device" "gsscale uses"
expect "info with an unknown device" 1 "$apps/gsscale-info" --device no-such-device
contains "info lists the devices" "matches no device"

expect "render torus" 0 "$apps/gsscale-render" --torus 2000 --orbit 2 --width 96 --height 64 --out "$tmp/torus"
exists "render torus frame" "$tmp/torus/frame_001.png"
printf 'ply\nformat binary_little_endian 1.0\nelement vertex 1000\nproperty float x\nend_header\n' >"$tmp/bad.ply"
expect "render a truncated PLY" 2 "$apps/gsscale-render" --ply "$tmp/bad.ply" --out "$tmp/bad.png"
contains "PLY error names the file" "bad.ply"
[ -e "$tmp/bad.png" ] && { echo "FAIL: a failed render left $tmp/bad.png"; failures=$((failures + 1)); }
expect "render with a bad flag" 2 "$apps/gsscale-render" --no-such-flag

# --eval-ply: a model from anywhere scored on a capture's test split, as the trainer scores its own.
expect "synth a tiny capture" 0 "$apps/gsscale-synth" object --out "$tmp/cap" --views 6 --size 64x48 -q --text
expect "train it" 0 "$apps/gsscale-train" --data "$tmp/cap" --out "$tmp/trained" --iterations 10 --test-every 3
expect "score its PLY" 0 "$apps/gsscale-train" --data "$tmp/cap" --out "$tmp/scored" --test-every 3 \
  --eval-ply "$tmp/trained/point_cloud.ply"
contains "the score line names the PLY" "point_cloud.ply: step 0"
if python3 - "$tmp/trained/metrics.json" "$tmp/scored/metrics.json" <<'PY'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:])
sys.exit(0 if a["per_image"] == b["per_image"] and a["num_gaussians"] == b["num_gaussians"] else 1)
PY
then passed=$((passed + 1)); else echo "FAIL: --eval-ply's metrics differ from the trainer's own"; failures=$((failures + 1)); fi
expect "score a truncated PLY" 2 "$apps/gsscale-train" --data "$tmp/cap" --out "$tmp/scored-bad" --eval-ply "$tmp/bad.ply"
contains "the PLY error names the file" "bad.ply"
[ -e "$tmp/scored-bad/metrics.json" ] && { echo "FAIL: a failed --eval-ply wrote metrics.json"; failures=$((failures + 1)); }
expect "--eval-ply with --resume" 2 "$apps/gsscale-train" --data "$tmp/cap" --out "$tmp/scored" --resume \
  --eval-ply "$tmp/trained/point_cloud.ply"

# The same capture as Blender and as nerfstudio files (colmap_to_transforms.py: the same images and
# cameras, the same test views): each trains and writes metrics.json, and each scores the COLMAP-trained
# model as the COLMAP capture does, which only holds if the poses survive the OpenGL round trip.
convert="$(dirname "${BASH_SOURCE[0]}")/colmap_to_transforms.py"
same_scores() {  # same_scores NAME A.json B.json: per-view PSNR equal within 0.01 dB, matched by file name
  if python3 - "$2" "$3" <<'PY'
import json, os, sys
a, b = ({os.path.basename(v["name"]): v["psnr"] for v in json.load(open(p))["per_image"]} for p in sys.argv[1:])
sys.exit(0 if a.keys() == b.keys() and all(abs(a[k] - b[k]) < 0.01 for k in a) else 1)
PY
  then passed=$((passed + 1)); else echo "FAIL: $1: per-view PSNR differ"; cat "$2" "$3"; failures=$((failures + 1)); fi
}
for fmt in blender nerfstudio; do
  expect "rewrite the capture as $fmt" 0 python3 "$convert" "$tmp/cap" "$tmp/$fmt" "$fmt" 3
  expect "train the $fmt capture" 0 "$apps/gsscale-train" --data "$tmp/$fmt" --out "$tmp/$fmt-out" --iterations 10 \
    --test-every 3
  exists "the $fmt run writes metrics.json" "$tmp/$fmt-out/metrics.json"
  contains "the $fmt run starts from random points" "random initial Gaussians"
  [ "$fmt" = blender ] && contains "Blender defaults to white" "Blender capture: white background"
  expect "score the COLMAP model on the $fmt capture" 0 "$apps/gsscale-train" --data "$tmp/$fmt" \
    --out "$tmp/$fmt-scored" --background 0,0,0 --eval-ply "$tmp/trained/point_cloud.ply"
  if grep -q "white background" "$tmp/out"; then
    echo "FAIL: $fmt: an explicit --background still got the Blender white default"; failures=$((failures + 1))
  else passed=$((passed + 1)); fi
  same_scores "the COLMAP model on the $fmt capture" "$tmp/trained/metrics.json" "$tmp/$fmt-scored/metrics.json"
done

if [ -d "$shared/golden/small_raster" ]; then
  expect "golden raster set" 0 "$apps/gsscale-golden" "$shared/golden/small_raster" "$tmp/golden"
  for a in render alpha radii isect_ids grad_means grad_sh_coeffs grad_opacity_logits; do
    exists "golden writes $a" "$tmp/golden/$a.npy"
  done
  mkdir -p "$tmp/unknown"
  sed 's/"name": "render"/"name": "render_mystery"/' "$shared/golden/small_raster/manifest.json" >"$tmp/unknown/manifest.json"
  expect "golden set with an unknown output" 2 "$apps/gsscale-golden" "$tmp/unknown" "$tmp/unknown-out"
  contains "golden names the unknown array" "render_mystery"
  [ -e "$tmp/unknown-out" ] && { echo "FAIL: a failed golden run created its output folder"; failures=$((failures + 1)); }
else
  echo "skipped: golden app checks ($shared/golden is absent)"
fi

echo "$passed passed, $failures failed"
[ "$failures" -eq 0 ]
