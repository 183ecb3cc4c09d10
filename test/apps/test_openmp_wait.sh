#!/usr/bin/env bash
# The apps run with OpenMP's passive wait policy unless the user chose one (apps/app_common.h,
# prefer_passive_openmp_wait): gsscale-bench reports the policy it ran with, under no choice, an explicit
# OMP_WAIT_POLICY and a GOMP_SPINCOUNT (which is a choice too: the policy stays unset).
# Usage: test_openmp_wait.sh APPS_DIR
set -uo pipefail
apps="$1"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

policy() {  # policy ENV...: the omp_wait_policy gsscale-bench host-adam reports when run under env ENV...
  if ! env -u OMP_WAIT_POLICY -u GOMP_SPINCOUNT "$@" "$apps/gsscale-bench" host-adam --rows 2000 --warmup 1 \
      --steps 1 --modes dense --json "$tmp/h.json" >"$tmp/out" 2>&1; then
    echo "FAIL: gsscale-bench host-adam exited non-zero under $*" >&2; sed 's/^/    /' "$tmp/out" >&2; exit 1
  fi
  python3 -c 'import json, sys; print(json.load(open(sys.argv[1]))["machine"]["omp_wait_policy"])' "$tmp/h.json"
}

fail=0
check() {  # check EXPECTED ENV...
  local expected="$1"; shift
  local got; got="$(policy "$@")" || exit 1
  if [ "$got" != "$expected" ]; then echo "FAIL: under $*: policy '$got', expected '$expected'"; fail=1; fi
}
check passive X=1
check active OMP_WAIT_POLICY=active
check "" GOMP_SPINCOUNT=1000
exit $fail
