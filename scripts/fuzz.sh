#!/usr/bin/env bash
# Builds the libFuzzer harnesses (preset fuzz: clang, ASan + UBSan, build-fuzz/) and runs each
# one from its seed corpus in fuzz/corpus/<target>. A crash, a sanitizer report, a leak, a
# timeout or an out-of-memory in any target fails the script (exit 1); the input that did it is
# kept as build-fuzz/artifacts/<target>-crash-* (re-run: build-fuzz/bin/fuzz-<target> FILE).
#
#   scripts/fuzz.sh --short              CI: 20,000 executions per target, fixed seed (about 1-2 min)
#   scripts/fuzz.sh --long               1,000,000 executions per target (docs/RELIABILITY.md)
#   scripts/fuzz.sh --runs N [TARGET...] N executions of the named targets
# --no-build skips configuring and building. New inputs the fuzzer finds go to a scratch copy
# of the corpus (build-fuzz/corpus-work/<target>), never into the repository.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="$(cd "$here/.." && pwd)"
cd "$root"

runs=""
seed_args=()
build=1
targets=()
while (($#)); do
  case "$1" in
    --short) runs=20000; seed_args=(-seed=1) ;;
    --long) runs=1000000 ;;
    --runs) runs="$2"; shift ;;
    --no-build) build=0 ;;
    -h|--help) sed -n '2,12p' "$0"; exit 0 ;;
    -*) echo "fuzz.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
    *) targets+=("$1") ;;
  esac
  shift
done
if [[ -z "$runs" ]]; then
  echo "fuzz.sh: say --short, --long or --runs N (see --help)" >&2
  exit 2
fi
if ((${#targets[@]} == 0)); then
  for d in fuzz/corpus/*/; do targets+=("$(basename "$d")"); done
fi

if ((build)); then
  start=$(date +%s)
  cmake --preset fuzz >/dev/null
  cmake --build --preset fuzz -j "$(nproc)"
  echo "fuzz.sh: build took $(($(date +%s) - start)) s"
fi

# UBSan reports must stop the run (by default it prints and goes on); leaks count as findings.
export ASAN_OPTIONS="${ASAN_OPTIONS:-abort_on_error=1:detect_leaks=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-halt_on_error=1:print_stacktrace=1}"

mkdir -p build-fuzz/artifacts build-fuzz/logs
failed=()
printf '%-20s %10s %8s %10s\n' target executions seconds exec/s
for t in "${targets[@]}"; do
  bin="build-fuzz/bin/fuzz-$t"
  [[ -x "$bin" ]] || { echo "fuzz.sh: no harness $bin" >&2; exit 2; }
  work="build-fuzz/corpus-work/$t"
  rm -rf "$work" && mkdir -p "$work"
  log="build-fuzz/logs/$t.log"
  t0=$(date +%s.%N)
  rc=0
  "$bin" -runs="$runs" "${seed_args[@]}" -timeout=10 -rss_limit_mb=2048 -max_len=8192 -print_final_stats=1 \
    -artifact_prefix="build-fuzz/artifacts/$t-" "$work" "fuzz/corpus/$t" >"$log" 2>&1 || rc=$?
  t1=$(date +%s.%N)
  # libFuzzer's own count ("Done N runs in S second(s)") and its rate over the whole run.
  done_runs=$(sed -n 's/^Done \([0-9]*\) runs in.*/\1/p' "$log" | tail -1)
  secs=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.1f", b - a }')
  # Executions per wall-clock second, start-up and corpus loading included.
  rate=$(awk -v n="${done_runs:-0}" -v s="$secs" 'BEGIN { if (s > 0) printf "%d", n / s; else print "-" }')
  printf '%-20s %10s %8s %10s\n' "$t" "${done_runs:--}" "$secs" "${rate:--}"
  if ((rc != 0)) || [[ -z "$done_runs" ]]; then
    failed+=("$t")
    echo "fuzz.sh: $t FAILED (exit $rc), log $log:" >&2
    grep -E "ERROR|SUMMARY|runtime error|invariant failed|artifact_prefix|Test unit written" "$log" | head -20 >&2 || true
  fi
done
if ((${#failed[@]})); then
  echo "fuzz.sh: findings in: ${failed[*]}" >&2
  exit 1
fi
echo "fuzz.sh: all ${#targets[@]} targets ran $runs executions without a finding"
