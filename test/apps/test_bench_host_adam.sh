#!/usr/bin/env bash
# gsscale-bench's Adam and CPU figures exist and are consistent (their values are not judged here): offload on a
# tiny city, where every gsscale row must report its host Adam (issue 14: the counter was once left
# unconnected and every row said null) and its ratio to the triad measured after each of its turns, with
# the modes taking turns (--interleave) and one after the other; host-adam on a few thousand rows, with
# exact mode's arithmetic ceiling, and device-adam's groups of kernels.
# Usage: test_bench_host_adam.sh APPS_DIR
set -uo pipefail
apps="$1"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

if ! "$apps/gsscale-bench" offload --gaussians 3000 --width 64 --height 48 --grid 3 --warmup 1 --steps 2 \
    --stage-steps 1 --no-prime --modes none,gsscale,gsscale-no-forwarding,gsscale-no-deferred,gsscale-approx \
    --interleave 1 --json "$tmp/offload.json" >"$tmp/out" 2>&1; then
  echo "FAIL: gsscale-bench offload --interleave 1 exited non-zero"; sed 's/^/    /' "$tmp/out"; exit 1
fi
if ! "$apps/gsscale-bench" offload --scene "$tmp/city" --gaussians 3000 --width 64 --height 48 --grid 3 --warmup 1 \
    --steps 2 --stage-steps 1 --no-prime --modes gsscale --json "$tmp/offload-one.json" >"$tmp/out" 2>&1; then
  echo "FAIL: gsscale-bench offload exited non-zero"; sed 's/^/    /' "$tmp/out"; exit 1
fi
python3 - "$tmp/offload.json" "$tmp/offload-one.json" <<'PY'
import json, sys
runs = json.load(open(sys.argv[1]))["runs"]
one = json.load(open(sys.argv[2]))["runs"]
bad = []
# Two turns of one step each, a triad after each; alone, one turn of both steps and one triad.
for r, turns in [(r, 2) for r in runs] + [(r, 1) for r in one]:
    mode = r["mode"]
    if "error" in r:
        bad.append(f"{mode}: {r['error']}")
        continue
    if len(r.get("ms_per_step_all", [])) != 2:
        bad.append(f"{mode}: {len(r.get('ms_per_step_all', []))} measured steps, expected 2")
    # The step's CPU time (every thread of the process) over wall time x cores: a fraction, up to a little
    # over 1 for the clocks' granularity, and CPU time was spent (the step ran).
    busy, cpu = r.get("cpu_busy"), r.get("cpu_ms_per_step")
    if not isinstance(busy, (int, float)) or not 0 < busy <= 1.05 or not isinstance(cpu, (int, float)) or not cpu > 0:
        bad.append(f"{mode}: cpu_busy = {busy!r}, cpu_ms_per_step = {cpu!r}")
    triads = r.get("triad_gbps_all", [])
    if len(triads) != turns or not all(t > 0 for t in triads):
        bad.append(f"{mode}: triad_gbps_all = {triads!r}, expected {turns} positive figures")
    if not mode.startswith("gsscale"):
        if r.get("host_adam_gbps") is not None:
            bad.append(f"{mode}: a host Adam figure in a mode without one")
        continue
    for key in ("host_adam_gbps", "host_adam_vs_triad", "host_adam_ms_per_step", "host_adam_ms", "host_adam_bytes_per_step"):
        if not isinstance(r.get(key), (int, float)) or not r[key] > 0:
            bad.append(f"{mode}: {key} = {r.get(key)!r}, expected a positive number")
    rows = r.get("host_adam_rows_per_step") or {}
    dense = mode == "gsscale-no-deferred"
    # moved = touched - ahead (moved already by exact mode's in-place forwarding) + forced, per step on
    # average (each figure rounded down alone, so within 2).
    want = rows.get("touched", 0) - rows.get("ahead", 0) + rows.get("forced", 0)
    if not rows.get("touched", 0) > 0 or (not dense and abs(rows.get("moved", 0) - want) > 2):
        bad.append(f"{mode}: host_adam_rows_per_step = {rows!r}")
    if mode == "gsscale" and not rows.get("ahead", 0) > 0:
        bad.append(f"{mode}: no row moved ahead by forwarding ({rows!r})")
    if mode == "gsscale-approx" and rows.get("ahead", 0) != 0:
        bad.append(f"{mode}: rows moved ahead in approx mode ({rows!r})")
    overlap = r.get("overlap_fraction")
    if not isinstance(overlap, (int, float)) or not 0 <= overlap <= 1:
        bad.append(f"{mode}: overlap_fraction = {overlap!r}, expected a fraction")
    elif mode == "gsscale-no-forwarding" and overlap != 0:
        bad.append(f"{mode}: overlap_fraction = {overlap}, but the host Adam runs inside the step")
    if dense and rows.get("moved") != r.get("num_gaussians"):
        bad.append(f"{mode}: dense Adam moved {rows.get('moved')} rows of {r.get('num_gaussians')}")
if len(runs) != 5:
    bad.append(f"{len(runs)} rows, expected 5")
for b in bad:
    print("FAIL:", b)
sys.exit(1 if bad else 0)
PY
[ $? -eq 0 ] || exit 1

if ! "$apps/gsscale-bench" host-adam --rows 20000 --warmup 17 --steps 2 --json "$tmp/host-adam.json" >"$tmp/out" 2>&1; then
  echo "FAIL: gsscale-bench host-adam exited non-zero"; sed 's/^/    /' "$tmp/out"; exit 1
fi
python3 - "$tmp/host-adam.json" <<'PY'
import json, sys
runs = json.load(open(sys.argv[1]))["runs"]
bad = []
if [r["mode"] for r in runs] != ["dense", "exact", "approx"]:
    bad.append(f"modes {[r['mode'] for r in runs]}")
for r in runs:
    for key in ("host_adam_ms", "host_adam_gbps", "host_adam_vs_triad", "floor_gbps", "triad_gbps", "forward_ms"):
        if not isinstance(r.get(key), (int, float)) or not r[key] > 0:
            bad.append(f"{r['mode']}: {key} = {r.get(key)!r}")
    rows = r.get("host_adam_rows_per_step", {})
    if r["mode"] == "dense" and rows.get("moved") != 20000:
        bad.append(f"dense moved {rows.get('moved')} rows of 20000")
    if r["mode"] != "dense" and not (0 < rows.get("touched", 0) and 0 < rows.get("moved", 0) < 20000 and
                                     abs(rows["moved"] - (rows["touched"] - rows.get("ahead", 0) + rows.get("forced", 0))) <= 2):
        bad.append(f"{r['mode']}: rows {rows}")
    if r["mode"] != "dense" and not rows.get("forced", 0) > 0:
        bad.append(f"{r['mode']}: no forced rows after 17 steps")
    # Exact mode's arithmetic ceiling: as many float moves as the rows' replays (at most 16 a row), at a rate.
    arith = r.get("exact_arithmetic")
    if r["mode"] == "exact":
        moves = (arith or {}).get("float_moves_per_step", 0)
        if not (arith and arith.get("float_moves_per_s", 0) > 0 and arith.get("ceiling_ms", 0) > 0):
            bad.append(f"exact: exact_arithmetic = {arith!r}")
        elif not rows.get("moved", 0) * 49 <= moves <= rows.get("moved", 0) * 49 * 16:
            bad.append(f"exact: {moves} float moves for {rows.get('moved')} rows of 49 floats")
    elif arith is not None:
        bad.append(f"{r['mode']}: an exact-mode ceiling in {r['mode']} mode")
for b in bad:
    print("FAIL:", b)
sys.exit(1 if bad else 0)
PY
[ $? -eq 0 ] || exit 1

# device-adam: both groups, and the geometry with the cull check both ways, timed; their bytes those of the tensors; a bad option is refused.
if ! "$apps/gsscale-bench" device-adam --rows 5000 --repeats 2 --json "$tmp/device-adam.json" >"$tmp/out" 2>&1; then
  echo "FAIL: gsscale-bench device-adam exited non-zero"; sed 's/^/    /' "$tmp/out"; exit 1
fi
python3 - "$tmp/device-adam.json" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
bad = []
for name, least in (("geometry", 5000 * 244), ("appearance", 5000 * 49 * 28)):
    e = j.get(name) or {}
    for key in ("ms", "gbps", "vs_triad"):
        if not isinstance(e.get(key), (int, float)) or not e[key] > 0:
            bad.append(f"{name}: {key} = {e.get(key)!r}")
    if not least <= e.get("bytes", 0) <= least * 1.2:
        bad.append(f"{name}: {e.get('bytes')} bytes, expected about {least}")
# The geometry step with the cull index's check, both ways, and their ratio.
check = j.get("geometry_and_cull_check") or {}
for way in ("separate", "fused"):
    if not isinstance((check.get(way) or {}).get("ms"), (int, float)) or not check[way]["ms"] > 0:
        bad.append(f"geometry_and_cull_check: {way} = {check.get(way)!r}")
if not bad and abs(check.get("fused_vs_separate", 0) - check["fused"]["ms"] / check["separate"]["ms"]) > 1e-9:
    bad.append(f"geometry_and_cull_check: fused_vs_separate = {check.get('fused_vs_separate')!r}")
for b in bad:
    print("FAIL:", b)
sys.exit(1 if bad else 0)
PY
[ $? -eq 0 ] || exit 1
if "$apps/gsscale-bench" device-adam --visible 2 >"$tmp/out" 2>&1 || ! grep -q -- "--visible" "$tmp/out"; then
  echo "FAIL: device-adam --visible 2 was not refused with a message naming the option"; sed 's/^/    /' "$tmp/out"; exit 1
fi
