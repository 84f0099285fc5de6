#!/usr/bin/env bash
# Runs the libFuzzer harnesses of fuzz/ (built beforehand, docs/FUZZING.md; this script builds nothing) one
# after the other, each for a given time, under a memory bound, and prints one table row per harness:
# executions, exec/s, coverage (libFuzzer's cov and ft), peak RSS and findings (crash, leak, oom, timeout
# files written by libFuzzer).
#
#   tools/fuzz.sh [--build DIR] [--seconds N] [--rss-mb N] [--keep-going] [--out DIR] [HARNESS...]
#
#   --build DIR     the MM_FUZZ build folder (default build-fuzz); fuzzers in DIR/fuzz/<harness>_fuzzer
#   --seconds N     time per harness (default 60)
#   --rss-mb N      libFuzzer's -rss_limit_mb (default 512): the memory bound of a reader
#   --malloc-mb N   libFuzzer's -malloc_limit_mb, the largest single allocation (default 1048576: only the
#                   RSS bound counts, as HDF5 asks for huge blocks it never touches on damaged files)
#   --keep-going    libFuzzer's fork mode (-fork=1 -ignore_crashes=1 ...): record every finding and go on,
#                   instead of stopping at the first one
#   --summarize DIR prints the table of an earlier run's DIR again (runs nothing)
#   --out DIR       logs and findings (default DIR/fuzz-runs/<date>); the growing corpus of each harness
#                   is kept in <build>/fuzz-corpus/<harness> across runs
#   HARNESS...      names (default: all): model fit track correspondence scan_exr obj ply landmarks
#                   phonemes coefficients wav image
# Exit status 1 when any harness had a finding. MM_FUZZ_SKIP_KNOWN_FAULTS=1 skips the faults of issue 20
# (fixed since; for fuzzing an older build: fuzz/fuzz_targets.h).
set -euo pipefail

status=0

# One row per harness from the logs and finding files in $out.
table() {
  local rows=() h log last execs cov ft rss_kb n_findings rate findings elapsed
  for h in "${harnesses[@]}"; do
    log="$out/$h.log"
    findings="$out/$h"
    [ -f "$log" ] || continue
    # Fork mode prints "#N: cov: C ft: F corp: ... exec/s E ..."; the normal mode "#N <event> cov: C ft: F ...
    # exec/s: E rss: ..." and, with -print_final_stats, stat::number_of_executed_units.
    last=$(grep -E '^#[0-9]+:?[[:space:]].*cov: ' "$log" | tail -1 || true)
    execs=$(grep -oE 'stat::number_of_executed_units:[[:space:]]+[0-9]+' "$log" | tail -1 | grep -oE '[0-9]+$' || true)
    [ -n "$execs" ] || execs=$(sed -E 's/^#([0-9]+).*/\1/' <<<"$last")
    cov=$(grep -oE 'cov: [0-9]+' <<<"$last" | grep -oE '[0-9]+' || echo "?")
    ft=$(grep -oE 'ft: [0-9]+' <<<"$last" | grep -oE '[0-9]+' || echo "?")
    rss_kb=$(grep -oE 'mm-fuzz-peak-rss-kb [0-9]+' "$out/$h.time" | grep -oE '[0-9]+$' || echo 0)
    n_findings=$(find "$findings" -maxdepth 1 -type f \( -name 'crash-*' -o -name 'leak-*' -o -name 'oom-*' \
                   -o -name 'timeout-*' \) | wc -l)
    [ "$n_findings" -eq 0 ] || status=1
    rate=$(grep -oE 'stat::average_exec_per_sec:[[:space:]]+[0-9]+' "$log" | tail -1 | grep -oE '[0-9]+$' || true)
    # Fork mode: executions over the time of the last status line.
    if [ -z "$rate" ]; then
      elapsed=$(grep -oE ' time: [0-9]+' <<<"$last" | head -1 | grep -oE '[0-9]+$' || true)
      [ -n "$elapsed" ] && [ "$elapsed" -gt 0 ] || elapsed=$seconds
      rate=$(( ${execs:-0} / elapsed ))
    fi
    rows+=("$(printf '%-15s %12s %8s %7s %7s %9s %8s' "$h" "${execs:-0}" "$rate" "$cov" "$ft" \
              "$(( rss_kb / 1024 ))MB" "$n_findings")")
  done

  printf '\n%-15s %12s %8s %7s %7s %9s %8s\n' harness executions exec/s cov ft peak-RSS findings
  printf '%s\n' "${rows[@]}"
  echo "(${seconds}s each; command: $(cat "$out/command" 2>/dev/null); logs and findings: $out)"
}

main() {
  local command_line="$0 $*"

  root=$(cd "$(dirname "$0")/.." && pwd)
  build="$root/build-fuzz"
  seconds=60
  rss_mb=512
  malloc_mb=1048576
  keep_going=0
  out=""
  harnesses=()
  summarize=""
  all=(model fit track correspondence scan_exr obj ply landmarks phonemes coefficients wav image)

  while [ $# -gt 0 ]; do
    case "$1" in
      --build) build=$(realpath "$2"); shift 2 ;;
      --seconds) seconds="$2"; shift 2 ;;
      --rss-mb) rss_mb="$2"; shift 2 ;;
      --malloc-mb) malloc_mb="$2"; shift 2 ;;
      --keep-going) keep_going=1; shift ;;
      --out) out="$2"; shift 2 ;;
      --summarize) summarize="$2"; shift 2 ;;
      -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d' | sed 's/^# \{0,1\}//'; exit 0 ;;
      -*) echo "fuzz.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
      *) harnesses+=("$1"); shift ;;
    esac
  done
  [ ${#harnesses[@]} -gt 0 ] || harnesses=("${all[@]}")
  [[ "$seconds" =~ ^[1-9][0-9]*$ ]] || { echo "fuzz.sh: --seconds must be a positive integer, found '$seconds'" >&2; exit 2; }
  [[ "$rss_mb" =~ ^[1-9][0-9]*$ ]] || { echo "fuzz.sh: --rss-mb must be a positive integer, found '$rss_mb'" >&2; exit 2; }
  for h in "${harnesses[@]}"; do
    [ -x "$build/fuzz/${h}_fuzzer" ] || {
      echo "fuzz.sh: no fuzzer $build/fuzz/${h}_fuzzer (build it: docs/FUZZING.md)" >&2
      exit 2
    }
  done
  if [ -n "$summarize" ]; then
    out=$(realpath "$summarize")
    seconds=$(cat "$out/seconds" 2>/dev/null || echo "$seconds")
    table
    return
  fi
  [ -n "$out" ] || out="$build/fuzz-runs/$(date +%Y%m%d-%H%M%S)"
  mkdir -p "$out"
  out=$(realpath "$out")

  # ASan's quarantine of freed memory (default 256 MB) is kept at 64 MB so that the memory bound measures the
  # readers, not the sanitizer's bookkeeping. A malloc that cannot be served returns NULL (HDF5 asks for
  # sizes from damaged metadata and handles NULL; a failed operator new is still ASan's out-of-memory
  # finding); what a reader really uses counts against -rss_limit_mb. HDF5's own leaks on damaged
  # files are suppressed (fuzz/lsan.supp).
  export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:quarantine_size_mb=64:allocator_may_return_null=1}"
  export LSAN_OPTIONS="${LSAN_OPTIONS:-suppressions=$root/fuzz/lsan.supp}"
  export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
  echo "$seconds" >"$out/seconds"
  echo "$command_line" >"$out/command"
  for h in "${harnesses[@]}"; do
    corpus="$build/fuzz-corpus/$h"
    findings="$out/$h"
    mkdir -p "$corpus" "$findings"
    log="$out/$h.log"
    args=(-max_total_time="$seconds" -rss_limit_mb="$rss_mb" -malloc_limit_mb="$malloc_mb" -timeout=10
          -print_final_stats=1 -artifact_prefix="$findings/")
    [ "$keep_going" -eq 0 ] || args+=(-fork=1 -ignore_crashes=1 -ignore_ooms=1 -ignore_timeouts=1)
    echo "fuzz.sh: $h for ${seconds}s (log $log)" >&2
    # GNU time's %M: the peak RSS (kB) of the fuzzer and of any process it waited for (fork mode's workers).
    /usr/bin/time -f "mm-fuzz-peak-rss-kb %M" -o "$out/$h.time" \
      "$build/fuzz/${h}_fuzzer" "${args[@]}" "$corpus" "$root/fuzz/corpus/$h" >"$log" 2>&1 || true
  done
  table
}

main "$@"
exit $status
