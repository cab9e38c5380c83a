#!/usr/bin/env bash
# Builds the libFuzzer targets (fuzz/, clang + ASan + UBSan) and runs each from its seed corpus
# (fuzz/corpus/TARGET, never written) with a work corpus in build/fuzz/corpus/TARGET.
#   scripts/fuzz.sh                       about a minute per target, two at a time (the test command)
#   scripts/fuzz.sh --runs 10000000       the long run of docs/reliability.md
#   scripts/fuzz.sh --seconds 300 datagram server
# Prints a table of executions per target; exits non-zero if any target found a crash, a leak,
# a timeout or ran out of memory (the input is kept in build/fuzz/artifacts/).
# FUZZ_BUILD=DIR builds and works there instead of build/fuzz (two runs side by side).
set -euo pipefail
cd "$(dirname "$0")/.."

limit=(-max_total_time=60)
jobs=2
targets=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) limit=(-max_total_time="$2"); shift 2 ;;
    --runs) limit=(-runs="$2"); jobs=1; shift 2 ;;
    --jobs) jobs="$2"; shift 2 ;;
    -h|--help) sed -n '2,8p' "$0"; exit 0 ;;
    -*) echo "fuzz.sh: unknown option $1" >&2; exit 2 ;;
    *) targets+=("$1"); shift ;;
  esac
done
all=(datagram server rig profile model config keys recording)
[ ${#targets[@]} -eq 0 ] && targets=("${all[@]}")

command -v clang++ >/dev/null || { echo "fuzz.sh: clang++ not found (scripts/install-debian-deps.sh installs it)" >&2; exit 2; }
out="${FUZZ_BUILD:-build/fuzz}"
export out
cmake -S fuzz -B "$out" -G Ninja -DCMAKE_CXX_COMPILER=clang++ >/dev/null
cmake --build "$out" -j "$(nproc 2>/dev/null || echo 2)"

mkdir -p "$out/artifacts" "$out/logs"
run_one() {
  local t="$1"; shift
  mkdir -p "$out/corpus/$t"
  local start=$SECONDS rc=0
  ASAN_OPTIONS=detect_leaks=1 "$out/fuzz_$t" "$@" -timeout=10 -rss_limit_mb=2048 -max_len=16384 \
    -close_fd_mask=2 -print_final_stats=1 -artifact_prefix="$out/artifacts/$t-" \
    "$out/corpus/$t" "fuzz/corpus/$t" >"$out/logs/$t.log" 2>&1 || rc=$?
  echo "$t $rc $((SECONDS - start))" >"$out/logs/$t.result"
}
export -f run_one
printf '%s\n' "${targets[@]}" | xargs -P "$jobs" -I{} bash -c 'run_one "$@"' _ {} "${limit[@]}"

failed=0
printf '%-10s %14s %8s %10s  %s\n' target executions seconds "exec/s" result
for t in "${targets[@]}"; do
  read -r _ rc secs <"$out/logs/$t.result"
  runs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$out/logs/$t.log" | grep -o '[0-9]*$' || echo 0)
  result=ok
  if [ "$rc" -ne 0 ]; then
    result="FAILED (rc $rc): $(grep -m1 -E 'ERROR|runtime error|SUMMARY' "$out/logs/$t.log" || true)"
    failed=1
  fi
  printf '%-10s %14s %8s %10s  %s\n' "$t" "$runs" "$secs" "$(( runs / (secs > 0 ? secs : 1) ))" "$result"
done
exit $failed
