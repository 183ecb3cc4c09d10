#!/usr/bin/env bash
# gsscale-train --partition end to end (docs/scale-out.md) on a small city-aerial capture (2 blocks, 96x72):
#   - one cell is the plain run, bit for bit (same views, points, seed and scene scale);
#   - two cells in sequence: the partition, the cells' folders and the merged model and metrics;
#   - under mpirun -np 2 the merged model is the sequential one's, byte for byte, in two offload modes;
#   - a run stopped by SIGTERM in its second cell resumes (--resume keeps the finished cell) to the same bytes;
#   - a failing cell names itself (and its rank) and nothing is merged; too many cells is refused (exit 2).
# Usage: test_partition.sh APPS_DIR HAVE_MPI (HAVE_MPI: 1 when gsscale-train was built with MPI; the
# sanitizer build has none, so its run skips the mpirun checks).
set -uo pipefail
apps="$1"
have_mpi="${2:-0}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*"; [ -s "$tmp/log" ] && sed 's/^/    /' "$tmp/log" | tail -25; exit 1; }

"$apps/gsscale-synth" city-aerial --blocks 2 --size 96x72 --out "$tmp/city" -q || fail "gsscale-synth"
train=("$apps/gsscale-train" --data "$tmp/city" --iterations 60 --no-lpips --sh-degree 1)

# mpirun -np 2 on this one machine: --oversubscribe since 2 ranks may exceed the cores; as root OpenMPI
# refuses to start without --allow-run-as-root (CI containers run the suite as root).
mpi=()
if [ "$have_mpi" = 1 ] && command -v mpirun >/dev/null; then
  mpi=(mpirun -np 2 --oversubscribe)
  [ "$(id -u)" -eq 0 ] && mpi+=(--allow-run-as-root)
else
  echo "partition: SKIP the mpirun checks (gsscale-train built without MPI, or no mpirun)"
fi

"${train[@]}" --out "$tmp/single" >"$tmp/log" 2>&1 || fail "plain run"
"${train[@]}" --out "$tmp/one" --partition 1 >"$tmp/log" 2>&1 || fail "--partition 1"
cmp "$tmp/single/point_cloud.ply" "$tmp/one/point_cloud.ply" || fail "--partition 1 differs from the plain run"
echo "partition: one cell is the plain run, bit for bit"

"${train[@]}" --out "$tmp/seq" --partition 2 >"$tmp/log" 2>&1 || fail "--partition 2 in sequence"
for f in partition.json point_cloud.ply metrics.json cells/0/core.ply cells/1/core.ply cells/0/cell.json cells/1/cell.json \
         cells/0/checkpoint/state.json cells/1/checkpoint/state.json; do
  [ -s "$tmp/seq/$f" ] || fail "--partition 2 wrote no $f"
done
python3 - "$tmp/seq" <<'EOF' || fail "--partition 2: partition.json / metrics.json"
import json, sys
out = sys.argv[1]
p = json.load(open(out + "/partition.json"))
m = json.load(open(out + "/metrics.json"))
assert len(p["cells"]) == 2, p
views = set()
for c in p["cells"]:
    assert c["views"] and c["core_points"] > 0 and c["points"] >= c["core_points"], c
    views |= set(c["views"])
assert len(views) == 14, f"{len(views)} training views in the cells, the capture has 14"  # 16 views, every 8th held out
overlap = sum(len(c["views"]) for c in p["cells"]) / 14
assert abs(p["cells_per_training_view"] - overlap) < 1e-9 and 1 <= overlap <= 2, p["cells_per_training_view"]
assert m["partition"]["cells_per_training_view"] == p["cells_per_training_view"], m["partition"]
cells = m["partition"]["cells"]
assert [c["cell"] for c in cells] == [0, 1], cells
assert sum(c["gaussians_kept"] for c in cells) == m["num_gaussians"], (cells, m["num_gaussians"])
assert all(0 < c["gaussians_kept"] <= c["gaussians_trained"] and c["steps"] == 60 for c in cells), cells
assert m["test_views"] == 2 and m["psnr"] > 0, m
EOF
echo "partition: two cells in sequence, merged ($(sed -n 's/.*"num_gaussians": \([0-9]*\).*/\1/p' "$tmp/seq/metrics.json") Gaussians)"

if [ ${#mpi[@]} -gt 0 ]; then
  "${mpi[@]}" "${train[@]}" --out "$tmp/mpi" --partition 2 >"$tmp/log" 2>&1 || fail "mpirun --partition 2"
  grep -q "2 cells on 2 ranks" "$tmp/log" || fail "mpirun --partition 2 did not run on 2 ranks"
  cmp "$tmp/seq/point_cloud.ply" "$tmp/mpi/point_cloud.ply" || fail "2 ranks differ from the sequential cells"
  echo "partition: 2 MPI ranks give the sequential run's bytes"
fi

# gsscale mode: stopped by SIGTERM once the second cell has started, then resumed.
gs=("${train[@]}" --offload gsscale --partition 2)
: >"$tmp/log"
"${gs[@]}" --out "$tmp/stopped" >"$tmp/log" 2>&1 &
pid=$!
while kill -0 "$pid" 2>/dev/null && ! grep -q "^cell 1 of 2: \[" "$tmp/log"; do sleep 0.02; done
kill -TERM "$pid" 2>/dev/null
wait "$pid"
rc=$?
[ "$rc" -eq 130 ] || fail "SIGTERM in the second cell: exit $rc, expected 130"
[ -e "$tmp/stopped/point_cloud.ply" ] && fail "an interrupted run wrote the merged model"
[ -s "$tmp/stopped/cells/1/checkpoint/state.json" ] || fail "the interrupted cell left no checkpoint"
"${gs[@]}" --out "$tmp/stopped" --resume >"$tmp/log" 2>&1 || fail "--resume after SIGTERM"
grep -q "cell 0 of 2: finished earlier" "$tmp/log" || fail "--resume trained the finished cell again"
grep -q "cell 1 of 2: .*resumed at step" "$tmp/log" || fail "--resume did not continue the second cell's checkpoint"
if [ ${#mpi[@]} -gt 0 ]; then
  "${mpi[@]}" "${gs[@]}" --out "$tmp/gs_ref" >"$tmp/log" 2>&1 || fail "mpirun --offload gsscale --partition 2"
else
  "${gs[@]}" --out "$tmp/gs_ref" >"$tmp/log" 2>&1 || fail "--offload gsscale --partition 2"
fi
cmp "$tmp/gs_ref/point_cloud.ply" "$tmp/stopped/point_cloud.ply" || fail "stopped and resumed differs from a straight run"
echo "partition: gsscale mode stopped in cell 1 and resumed gives a straight run's bytes${mpi:+ (the straight run on 2 ranks)}"

# A cell that cannot be trained (its folder is a file): named with its rank; nothing merged, exit 1.
mkdir -p "$tmp/bad/cells" && : >"$tmp/bad/cells/1"
if [ ${#mpi[@]} -gt 0 ]; then
  "${mpi[@]}" "${train[@]}" --out "$tmp/bad" --partition 2 >"$tmp/log" 2>&1 && fail "a failing cell exited 0"
  grep -q "error: cell 1 on rank 1: " "$tmp/log" || fail "the failing cell's rank and cell are not named"
else
  "${train[@]}" --out "$tmp/bad" --partition 2 >"$tmp/log" 2>&1 && fail "a failing cell exited 0"
  grep -q "error: cell 1: " "$tmp/log" || fail "the failing cell is not named"
fi
[ -e "$tmp/bad/point_cloud.ply" ] && fail "a failed run wrote the merged model"
grep -q "nothing merged" "$tmp/log" || fail "no 'nothing merged' line"
echo "partition: a failing cell is named${mpi:+ with its rank}, nothing merged"

"${train[@]}" --out "$tmp/many" --partition 100000 >"$tmp/log" 2>&1
rc=$?
[ "$rc" -eq 2 ] || fail "--partition 100000: exit $rc, expected 2"
grep -q "gsscale-train: error: partition_scene: 100000 cells but only" "$tmp/log" || fail "--partition 100000: message"
[ -e "$tmp/many/point_cloud.ply" ] && fail "a refused partition wrote a model"
echo "partition: more cells than points refused (exit 2)"
echo "partition: PASS"
