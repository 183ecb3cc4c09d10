#!/usr/bin/env bash
# Bad captures and bad synth options end to end. gsscale-train on a COLMAP capture with one image that is
# corrupt (random bytes, empty, truncated PNG / JPEG) or of another size than its camera, or on a Blender
# or nerfstudio capture with a malformed transforms file or image, must stop with one error line naming
# the file (and the field), exit status 1 or 2, and write nothing to --out. gsscale-synth with a
# malformed option (scene, effect, --size, --views, an output it cannot write) must do the same.
# Usage: test_bad_captures.sh APPS_DIR SHARED_DATA_DIR
set -uo pipefail
apps="$1"
shared="$2"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
failures=0
passed=0
fail() { echo "FAIL: $*"; sed 's/^/    /' "$tmp/log" | tail -15; failures=$((failures + 1)); }

# Cases that fail today for a reason outside gsscale's reach, reported as KNOWN GAP instead of failing (none
# now: a truncated PNG made libpng print its own messages until check_png_chunks refused it first). A
# listed case that passes fails the test, so the list is emptied when that changes.
known_gaps=()
is_known_gap() { local g; for g in "${known_gaps[@]}"; do [ "$g" = "$1" ] && return 0; done; return 1; }

# refused NAME TEXT OUT COMMAND...: exit status 1 or 2, exactly one line "<app>: error: ..." and no other
# line saying "error" (a library's own messages), the error line contains TEXT, and OUT is absent or empty.
refused() {
  local name="$1" text="$2" out="$3"
  shift 3
  "$@" >"$tmp/log" 2>&1
  local rc=$?
  local ours others why=""
  ours=$(grep -cE '^gsscale-[a-z]+: error: ' "$tmp/log")
  others=$(grep -viE '^gsscale-[a-z]+: error: ' "$tmp/log" | grep -ci "error")
  # Every reason, not just the first, so that a known gap's line says all that is wrong.
  [ "$rc" -eq 1 ] || [ "$rc" -eq 2 ] || why+="exit status $rc, expected 1 or 2; "
  [ "$ours" -eq 1 ] || why+="$ours error lines, expected 1; "
  grep -E '^gsscale-[a-z]+: error: ' "$tmp/log" | grep -qF -- "$text" || why+="no error line names '$text'; "
  [ "$others" -eq 0 ] || why+="$others more lines say 'error' (a library's messages); "
  if [ -e "$out" ] && [ -n "$(ls -A "$out")" ]; then why+="left $(ls -A "$out" | tr '\n' ' ')in --out; "; fi
  if is_known_gap "$name"; then
    if [ -n "$why" ]; then echo "KNOWN GAP: $name: $why"; sed 's/^/    /' "$tmp/log" | grep -v '^    \[' | tail -6
    else echo "FAIL: $name passes now: remove it from known_gaps"; failures=$((failures + 1)); fi
  elif [ -n "$why" ]; then fail "$name: $why"
  else
    passed=$((passed + 1))
    echo "ok: $name -> $(grep -m1 -oE 'error: .*' "$tmp/log" | cut -c1-150)"
  fi
}

# parse_refused NAME TEXT OUT COMMAND...: a command line the option parser refuses: exit status 2, TEXT
# in the message, OUT not created.
parse_refused() {
  local name="$1" text="$2" out="$3"
  shift 3
  "$@" >"$tmp/log" 2>&1
  local rc=$?
  if [ "$rc" -ne 2 ]; then fail "$name: exit status $rc, expected 2"
  elif ! grep -qF -- "$text" "$tmp/log"; then fail "$name: the message lacks '$text'"
  elif [ -e "$out" ]; then fail "$name: $out was created"
  else passed=$((passed + 1)); echo "ok: $name -> $(head -1 "$tmp/log" | cut -c1-150)"; fi
}

# capture SRC NAME: a writable copy of SRC at $tmp/NAME (the caller breaks one file in it).
capture() { rm -rf "${tmp:?}/$2"; cp -r "$1" "$tmp/$2"; chmod -R u+w "$tmp/$2"; }

# A 6-view capture of 48x36 PNGs; 8 steps visit every training view, so an image that only fails when
# decoded (the header is intact) is decoded during the run.
"$apps/gsscale-synth" object --out "$tmp/good" --views 6 --size 48x36 --seed 3 -q --text || { echo "FAIL: gsscale-synth"; exit 1; }
"$apps/gsscale-synth" object --out "$tmp/other_size" --views 6 --size 40x30 --seed 3 -q || { echo "FAIL: gsscale-synth"; exit 1; }
train=("$apps/gsscale-train" --test-every 3 --sh-degree 0)
bad=view_00001.png

capture "$tmp/good" noise
head -c 3000 /dev/urandom >"$tmp/noise/images/$bad"
refused "random bytes named .png" "$bad" "$tmp/out_noise" "${train[@]}" --iterations 8 --data "$tmp/noise" --out "$tmp/out_noise"

capture "$tmp/good" empty
: >"$tmp/empty/images/$bad"
refused "empty image file" "$bad" "$tmp/out_empty" "${train[@]}" --iterations 8 --data "$tmp/empty" --out "$tmp/out_empty"

capture "$tmp/good" cut_png
size=$(stat -c %s "$tmp/good/images/$bad")
head -c $((size / 2)) "$tmp/good/images/$bad" >"$tmp/cut_png/images/$bad"
refused "truncated PNG" "$bad" "$tmp/out_cut_png" "${train[@]}" --iterations 8 --data "$tmp/cut_png" --out "$tmp/out_cut_png"

# view_00000 is a test view (--test-every 3): decoded only by the evaluation after training.
capture "$tmp/good" cut_png_test
size=$(stat -c %s "$tmp/good/images/view_00000.png")
head -c $((size / 2)) "$tmp/good/images/view_00000.png" >"$tmp/cut_png_test/images/view_00000.png"
refused "truncated PNG, a test view" view_00000.png "$tmp/out_cut_png_test" \
  "${train[@]}" --iterations 8 --data "$tmp/cut_png_test" --out "$tmp/out_cut_png_test"

capture "$tmp/good" resized
cp "$tmp/other_size/images/$bad" "$tmp/resized/images/$bad"
refused "image of another size than its camera" "$bad" "$tmp/out_resized" \
  "${train[@]}" --iterations 8 --data "$tmp/resized" --out "$tmp/out_resized"
refused "image of another size, --downscale 2" "$bad" "$tmp/out_resized2" \
  "${train[@]}" --iterations 8 --data "$tmp/resized" --out "$tmp/out_resized2" --downscale 2

capture "$tmp/good" noise2
head -c 3000 /dev/urandom >"$tmp/noise2/images/$bad"
refused "random bytes, --downscale 2" "$bad" "$tmp/out_noise2" \
  "${train[@]}" --iterations 8 --data "$tmp/noise2" --out "$tmp/out_noise2" --downscale 2

# JPEG: the shared book capture (7 views), its undistorted PINHOLE model; downscaled 8x to stay fast.
book="$shared/colmap/book/undistorted"
if [ -d "$book/images" ]; then
  jpg=frame_0005.jpg
  capture "$book" cut_jpg
  size=$(stat -c %s "$book/images/$jpg")
  head -c $((size / 3)) "$book/images/$jpg" >"$tmp/cut_jpg/images/$jpg"
  refused "truncated JPEG" "$jpg" "$tmp/out_cut_jpg" \
    "${train[@]}" --iterations 9 --data "$tmp/cut_jpg" --out "$tmp/out_cut_jpg"
  refused "truncated JPEG, --downscale 8" "$jpg" "$tmp/out_cut_jpg8" \
    "${train[@]}" --iterations 9 --data "$tmp/cut_jpg" --out "$tmp/out_cut_jpg8" --downscale 8
else
  echo "skipped: the JPEG cases ($book is absent)"
fi

# Blender and nerfstudio captures (the good capture rewritten by colmap_to_transforms.py), each with one
# thing wrong in its transforms file or images.
convert="$(dirname "${BASH_SOURCE[0]}")/colmap_to_transforms.py"
python3 "$convert" "$tmp/good" "$tmp/blender" blender 3 || { echo "FAIL: colmap_to_transforms.py blender"; exit 1; }
python3 "$convert" "$tmp/good" "$tmp/ns" nerfstudio 3 || { echo "FAIL: colmap_to_transforms.py nerfstudio"; exit 1; }
# edit_json FILE STATEMENT: runs the Python statement on the parsed file as `d` and writes it back.
edit_json() { python3 -c "import json, sys; d = json.load(open(sys.argv[1])); $2; json.dump(d, open(sys.argv[1], 'w'))" "$1"; }
case_no=0
# edited_refused SRC KIND NAME TEXT EDIT...: a copy of SRC, edited by the rest (run inside it), is refused.
edited_refused() {
  local src="$1" kind="$2" name="$3" text="$4" dir
  shift 4
  case_no=$((case_no + 1))
  dir="$tmp/edited_$case_no"
  capture "$src" "${dir##*/}"
  (cd "$dir" && eval "$@")
  refused "$kind: $name" "$text" "$dir-out" "${train[@]}" --iterations 4 --data "$dir" --out "$dir-out"
}
bl_refused() { edited_refused "$tmp/blender" Blender "$@"; }
ns_refused() { edited_refused "$tmp/ns" nerfstudio "$@"; }
bl_refused "a 3x4 transform_matrix" "transforms_train.json: frames[1].transform_matrix: expected 4x4 numbers" \
  'edit_json transforms_train.json "d[\"frames\"][1][\"transform_matrix\"].pop()"'
bl_refused "no camera_angle_x" "transforms_test.json: camera_angle_x: missing" \
  'edit_json transforms_test.json "del d[\"camera_angle_x\"]"'
bl_refused "camera_angle_x a string" "transforms_train.json: camera_angle_x: expected a number" \
  'edit_json transforms_train.json "d[\"camera_angle_x\"] = \"wide\""'
bl_refused "NaN in a matrix" "transforms_train.json: a non-finite number (NaN)" \
  'edit_json transforms_train.json "d[\"frames\"][0][\"transform_matrix\"][0][3] = float(\"nan\")"'
bl_refused "a scaled matrix" "frames[2].transform_matrix: the upper-left 3x3 is not a rotation" \
  'edit_json transforms_train.json "d[\"frames\"][2][\"transform_matrix\"][0][0] *= 2"'
bl_refused "file_path a number" "transforms_test.json: frames[0].file_path: expected a string" \
  'edit_json transforms_test.json "d[\"frames\"][0][\"file_path\"] = 5"'
bl_refused "no frames" "transforms_test.json: frames: empty" 'edit_json transforms_test.json "d[\"frames\"] = []"'
bl_refused "a missing image" "train/view_00002.png" 'rm train/view_00002.png'
bl_refused "an image of another size" "view_00004.png" "cp '$tmp/other_size/images/view_00004.png' train/"
bl_refused "no transforms_test.json" "transforms_test.json: missing" 'rm transforms_test.json'
bl_refused "not JSON" "transforms_train.json: not valid JSON" 'echo "{frames" > transforms_train.json'
ns_refused "no fl_x anywhere" "transforms.json: frames[0].fl_x: missing" 'edit_json transforms.json "del d[\"fl_x\"]"'
ns_refused "w disagrees with the image" "transforms.json frames[1] (w, h)" 'edit_json transforms.json "d[\"frames\"][1][\"w\"] = 40"'
ns_refused "distortion without --undistort" "--undistort" 'edit_json transforms.json "d[\"k1\"] = -0.1"'
ns_refused "fisheye" "camera_model: OPENCV_FISHEYE is not supported" \
  'edit_json transforms.json "d[\"camera_model\"] = \"OPENCV_FISHEYE\""'
ns_refused "a test list naming no frame" "test_filenames[0]: 'images/nope.png' is no frame's file_path" \
  'edit_json transforms.json "d[\"test_filenames\"][0] = \"images/nope.png\""'
ns_refused "no frames" "transforms.json: frames: empty" 'edit_json transforms.json "d[\"frames\"] = []"'
ns_refused "a missing image" "images/view_00001.png" 'rm images/view_00001.png'
ns_refused "ply_file_path missing" "ply_file_path" 'edit_json transforms.json "d[\"ply_file_path\"] = \"pc.ply\""'
mkdir -p "$tmp/nothing"
refused "no capture at all" "no capture found" "$tmp/nothing-out" "${train[@]}" --data "$tmp/nothing" --out "$tmp/nothing-out"

# gsscale-synth: malformed options. Each is refused before anything is written.
synth=("$apps/gsscale-synth" -q)
refused "synth: unknown scene" "unknown scene 'castle'" "$tmp/s1" "${synth[@]}" castle --out "$tmp/s1"
refused "synth: unknown effect" "unknown effect 'glitter'" "$tmp/s2" "${synth[@]}" object --effects +glitter --out "$tmp/s2"
refused "synth: bad effect value" "only aa takes a value" "$tmp/s3" "${synth[@]}" object --effects aa=0 --out "$tmp/s3"
for size in 320 320x 320x240x 0x240 x240 -5x10 99999999999x240 320x240junk; do
  refused "synth: --size $size" "--size" "$tmp/s4" "${synth[@]}" object --size "$size" --out "$tmp/s4"
done
refused "synth: --views -1" "--views -1" "$tmp/s5" "${synth[@]}" object --views -1 --out "$tmp/s5"
refused "synth: --views 10000000" "--views 10000000" "$tmp/s5" "${synth[@]}" object --views 10000000 --out "$tmp/s5"
parse_refused "synth: --views ten" "--views = ten" "$tmp/s5" "${synth[@]}" object --views ten --out "$tmp/s5"
refused "synth: no --out" "--out is required" "$tmp/s6" "${synth[@]}" object
: >"$tmp/a_file"
refused "synth: --out below a file" "$tmp/a_file" "$tmp/s7" "${synth[@]}" object --out "$tmp/a_file/cap"
refused "synth: --out is a file" "$tmp/a_file" "$tmp/s7" "${synth[@]}" object --out "$tmp/a_file"
refused "synth: --out under /proc" "/proc/gsscale_no_such" "$tmp/s7" "${synth[@]}" object --out /proc/gsscale_no_such/cap
# Nothing half-written beside the outputs either (the staging folders are siblings of the target).
leftovers=$(find "$tmp" -maxdepth 1 -name '*.tmp-*' | wc -l)
if [ "$leftovers" -ne 0 ]; then echo "FAIL: $leftovers staging folders left in $tmp"; failures=$((failures + 1)); fi

echo "$passed passed, $failures failed"
[ "$failures" -eq 0 ]
