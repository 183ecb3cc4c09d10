#!/usr/bin/env bash
# Fails when a Catch2 case name holds a ';' (ctest would split it and run nothing under that name).
# Usage: test_case_names.sh TEST_BINARY...
set -euo pipefail
bad=0
for bin in "$@"; do
  names="$("$bin" --list-test-names-only || true)"  # Catch2 v2 exits with the count listed
  [ -n "$names" ] || { echo "test_case_names: $bin lists no cases" >&2; exit 1; }
  if grep -n ';' <<<"$names" >&2; then
    echo "test_case_names: $(basename "$bin") has a case name with ';' (above); use ',' instead" >&2
    bad=1
  fi
done
exit "$bad"
