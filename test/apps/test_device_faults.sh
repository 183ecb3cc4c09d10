#!/usr/bin/env bash
# Device faults end to end: an OpenCL kernel that fails to build (GSS_KERNEL_DIR pointing at a broken copy
# of cl/) and, where gsscale-train has --device-budget, a budget the model cannot fit. Each must stop the
# trainer with one clear error (the kernel file and build log; the figures and what to change), exit
# status 1, and write no model or metrics. Usage: test_device_faults.sh APPS_DIR CL_SOURCE_DIR
set -uo pipefail
apps="$1"
cl_src="$2"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*"; [ -s "$tmp/log" ] && sed 's/^/    /' "$tmp/log" | tail -20; exit 1; }
no_outputs() {  # no model, metrics or checkpoint in $1
  for f in point_cloud.ply metrics.json checkpoint/state.json; do
    [ ! -e "$1/$f" ] || fail "$2: a failed run wrote $1/$f"
  done
}

"$apps/gsscale-synth" object --out "$tmp/scene" --views 6 --size 48x36 --seed 9 -q || fail "gsscale-synth"
train=("$apps/gsscale-train" --data "$tmp/scene" --iterations 5 --test-every 3 --sh-degree 0)

# A kernel build failure: one kernel file with a syntax error (the others intact), the binary cache off so
# the broken source is really compiled.
cp -r "$cl_src" "$tmp/cl"
printf '\nthis is not OpenCL C;\n' >>"$tmp/cl/project.cl"
GSS_KERNEL_DIR="$tmp/cl" GSS_NO_KERNEL_CACHE=1 "${train[@]}" --out "$tmp/broken" >"$tmp/log" 2>&1
rc=$?
[ "$rc" -eq 1 ] || fail "kernel build failure: exit status $rc, expected 1"
grep -q "building OpenCL program project.cl" "$tmp/log" || fail "the error does not name project.cl"
grep -q "build log" "$tmp/log" || fail "the error does not include the build log"
no_outputs "$tmp/broken" "kernel build failure"
echo "device faults: kernel build failure -> $(grep -m1 -o 'error: .*' "$tmp/log" | cut -c1-120)"

# The help text is read whole first: grep -q closing the pipe early would fail the test under pipefail.
help_text="$("$apps/gsscale-train" --help)"
if grep -q -- "--device-budget" <<<"$help_text"; then
  "${train[@]}" --out "$tmp/budget" --device-budget 64K >"$tmp/log" 2>&1
  rc=$?
  [ "$rc" -eq 1 ] || fail "device budget: exit status $rc, expected 1"
  grep -q "device budget of 64" "$tmp/log" || fail "the budget error does not give the budget"
  grep -q -- "--offload gsscale" "$tmp/log" || fail "the budget error does not say what to change"
  no_outputs "$tmp/budget" "device budget"
  echo "device faults: budget -> $(grep -m1 -o 'error: .*' "$tmp/log" | cut -c1-160)"
else
  echo "device faults: skipped the budget case (this gsscale-train has no --device-budget)"
fi
