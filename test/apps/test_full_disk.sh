#!/usr/bin/env bash
# A write that fails for lack of space (simulated with `ulimit -f`, a per-file size limit) stops the
# trainer with an error line naming the file and the reason, exit status 1, and leaves the previous run's
# outputs in the same --out untouched and no temporary file behind. gsscale-train ignores SIGXFSZ, so the
# limit fails the write (EFBIG) instead of killing the process. Usage: test_full_disk.sh APPS_DIR
set -uo pipefail
apps="$1"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*"; [ -s "$tmp/log" ] && sed 's/^/    /' "$tmp/log" | tail -20; exit 1; }

"$apps/gsscale-synth" object --out "$tmp/scene" --views 8 --size 48x36 --seed 5 -q || fail "gsscale-synth"
train=("$apps/gsscale-train" --data "$tmp/scene" --out "$tmp/out" --iterations 20 --test-every 4 --sh-degree 1)
"${train[@]}" >"$tmp/log" 2>&1 || fail "the first, unlimited run"
# Everything but train.csv, the log of the run in progress (rewritten by the next run from its start).
snapshot() { (cd "$tmp/out" && find . -type f ! -name train.csv | sort | xargs md5sum); }
snapshot >"$tmp/before"

# Half the final PLY's size: train.csv and the kernel cache fit, point_cloud.ply does not.
ply_kb=$(( $(stat -c %s "$tmp/out/point_cloud.ply") / 1024 ))
limit_kb=$(( ply_kb / 2 ))
(ulimit -f "$limit_kb"; exec "${train[@]}") >"$tmp/log" 2>&1
rc=$?
[ "$rc" -eq 1 ] || fail "exit status $rc with a ${limit_kb} KiB file size limit, expected 1"
grep -q "point_cloud.ply" "$tmp/log" || fail "the error does not name point_cloud.ply"
grep -q "File too large" "$tmp/log" || fail "the error does not give the reason (File too large)"
snapshot >"$tmp/after"
cmp -s "$tmp/before" "$tmp/after" || { diff "$tmp/before" "$tmp/after"; fail "the previous outputs changed"; }
leftovers=$(find "$tmp/out" -name '*.tmp*')
[ -z "$leftovers" ] || fail "temporary files left behind: $leftovers"
echo "full disk: ${limit_kb} KiB limit -> $(grep -o 'error: .*' "$tmp/log"); previous outputs intact"
