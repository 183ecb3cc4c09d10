#!/usr/bin/env bash
# Builds the libFuzzer targets (clang, ASan + UBSan, -DGSS_FUZZ=ON) in build-fuzz/ and runs each for
# SECONDS (default 60), one after another. Usage: scripts/fuzz.sh [SECONDS] [TARGET...]
#   TARGET: colmap_binary colmap_text ply npy checkpoint transforms (default: all).
# Each target grows a working corpus in build-fuzz/corpus/<target>/, seeded from test/fuzz/corpus/<target>/
# (the repository's seeds are never modified). A crash, hang (>10 s on one input), leak, sanitizer report
# or an exception other than gss::Error leaves a reproducer in build-fuzz/artifacts/<target>/ and makes the
# script exit 1 after the remaining targets ran. Replay one: build-fuzz/test/fuzz/fuzz_<target> FILE.
# Extra libFuzzer flags: FUZZ_FLAGS="-max_len=65536 ..." scripts/fuzz.sh 300 ply
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="${GSS_FUZZ_BUILD_DIR:-$root/build-fuzz}"
seconds="${1:-60}"
[ $# -gt 0 ] && shift
targets=("$@")
[ ${#targets[@]} -eq 0 ] && targets=(colmap_binary colmap_text ply npy checkpoint transforms image)

"$root/scripts/setup.sh"
# clang with libFuzzer and its OpenMP runtime (the project's CMake requires OpenMP), only for fuzzing.
missing=()
for p in clang libclang-rt-14-dev libomp-dev; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "fuzz: installing ${missing[*]}"
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $SUDO apt-get update -qq
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# GSS_SANITIZE adds ASan + UBSan to our code; fuzzer-no-link adds libFuzzer's coverage instrumentation to
# the readers (gss_core) as well as to the drivers.
cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ -DCMAKE_CXX_FLAGS="-fsanitize=fuzzer-no-link" \
  -DGSS_FUZZ=ON -DGSS_SANITIZE=ON -DGSS_BUILD_APPS=OFF >/dev/null
cmake --build "$build" -j 2 --target "${targets[@]/#/fuzz_}"

export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
export LSAN_OPTIONS="${LSAN_OPTIONS:-suppressions=$root/test/fuzz/lsan.supp}"
status=0
for t in "${targets[@]}"; do
  corpus="$build/corpus/$t"
  artifacts="$build/artifacts/$t"
  mkdir -p "$corpus" "$artifacts"
  cp -n "$root/test/fuzz/corpus/$t/"* "$corpus/" 2>/dev/null || true
  echo "fuzz: $t for ${seconds}s"
  # -timeout: one input running longer is a hang; -rss_limit_mb/-malloc_limit_mb: a reader that tries to
  # allocate what the file cannot hold is a finding too. -use_value_profile helps with magic numbers.
  log="$build/fuzz_$t.log"
  set +e
  # shellcheck disable=SC2086
  # image: the suppressed OpenImageIO leak is only recognised on a full malloc stack (slower, so only here).
  target_asan="$ASAN_OPTIONS"
  [ "$t" = image ] && target_asan="$ASAN_OPTIONS:fast_unwind_on_malloc=0"
  ASAN_OPTIONS="$target_asan" "$build/test/fuzz/fuzz_$t" -max_total_time="$seconds" -timeout=10 -rss_limit_mb=2048 -malloc_limit_mb=1024 \
    -use_value_profile=1 -print_final_stats=1 -artifact_prefix="$artifacts/" ${FUZZ_FLAGS:-} "$corpus" >"$log" 2>&1
  rc=$?
  set -e
  grep -E '^(#[0-9]+ +DONE|SUMMARY|fuzz finding|stat::number_of_executed_units|stat::average_exec_per_sec)' "$log" || true
  echo "fuzz: $t corpus now $(ls "$corpus" | wc -l) files"
  if [ $rc -ne 0 ] || ls "$artifacts"/* >/dev/null 2>&1; then
    echo "fuzz: $t FAILED (exit $rc), see $log and $artifacts/"
    status=1
  fi
done
exit $status
