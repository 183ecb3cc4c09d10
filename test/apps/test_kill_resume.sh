#!/usr/bin/env bash
# SIGKILL at random moments never loses more than the work since the last checkpoint: trains a tiny
# synthetic scene with a short --save-every, kills the trainer with SIGKILL at several random moments
# (each restart with --resume), checks after every kill that the checkpoint left behind loads
# (--eval-only), then resumes to the end and checks the final model is bit-identical to an uninterrupted
# run's (resume is exact). Usage: test_kill_resume.sh APPS_DIR [SEED]
set -uo pipefail
apps="$1"
seed="${2:-$RANDOM}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
RANDOM=$seed
echo "kill/resume: random seed $seed (rerun: $0 $apps $seed)"
fail() { echo "FAIL: $*"; [ -s "$tmp/log" ] && sed 's/^/    /' "$tmp/log" | tail -20; exit 1; }

"$apps/gsscale-synth" object --out "$tmp/scene" --views 12 --size 64x48 --seed 3 -q || fail "gsscale-synth"
train=("$apps/gsscale-train" --data "$tmp/scene" --iterations 150 --save-every 10 --test-every 4 --sh-degree 1
       --sh-degree-interval 50 --refine-start-iter 30 --refine-every 30 --refine-stop-iter 120 --reset-every 90)

"${train[@]}" --out "$tmp/straight" >"$tmp/log" 2>&1 || fail "uninterrupted run"

# Each try resumes and is killed at a random moment: once its progress line reaches a random step in its
# quarter of the run (so the kills spread over the whole run, whatever the machine's speed), plus a random
# 0-250 ms (so they land anywhere in a step, a PLY write or a checkpoint switch).
latest_step() { sed -n 's/.*\] \([0-9]*\)\/150 .*/\1/p' "$tmp/try.log" | tail -1; }
before_target() {  # the try is still running and has not reached its target step
  kill -0 "$pid" 2>/dev/null || return 1
  local s
  s=$(latest_step)
  [ -z "$s" ] || [ "$s" -lt "$target" ]
}
kills=0
for try in 1 2 3 4; do
  target=$((try * 36 - 30 + RANDOM % 30))
  extra_ms=$((RANDOM % 250))
  : >"$tmp/try.log"  # emptied before the start, so no earlier progress line is read
  "${train[@]}" --out "$tmp/killed" --resume >"$tmp/try.log" 2>&1 &
  pid=$!
  while before_target; do sleep 0.02; done
  sleep "$(printf '0.%03d' "$extra_ms")"
  if kill -KILL "$pid" 2>/dev/null; then
    wait "$pid" 2>/dev/null
    kills=$((kills + 1))
  else
    wait "$pid" || { cp "$tmp/try.log" "$tmp/log"; fail "try $try ended with an error before its kill"; }
  fi
  at="at step ${target}+${extra_ms} ms (last progress line: step $(latest_step))"
  if [ -d "$tmp/killed/checkpoint" ]; then
    step=$(sed -n 's/.*"step": \([0-9]*\).*/\1/p' "$tmp/killed/checkpoint/state.json")
    "$apps/gsscale-train" --data "$tmp/scene" --out "$tmp/killed" --eval-only --test-every 4 --sh-degree 1 \
      >"$tmp/log" 2>&1 || fail "the checkpoint left by kill $try ($at) does not load"
    echo "kill/resume: try $try killed $at; its checkpoint (step $step) loads"
  else
    echo "kill/resume: try $try killed $at, before the first checkpoint"
  fi
done
[ "$kills" -ge 3 ] || fail "only $kills of 4 tries were killed mid-run"

"${train[@]}" --out "$tmp/killed" --resume >"$tmp/log" 2>&1 || fail "final resume"
cmp "$tmp/straight/point_cloud.ply" "$tmp/killed/point_cloud.ply" ||
  fail "the resumed model differs from the uninterrupted run's"
leftovers=$(find "$tmp/killed" -name '*.tmp*' | wc -l)
[ "$leftovers" -eq 0 ] || fail "temporary files left behind: $(find "$tmp/killed" -name '*.tmp*')"
echo "kill/resume: $kills kills, final model identical to the uninterrupted run's"
