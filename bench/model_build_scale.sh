#!/usr/bin/env bash
# Benchmark of `mm-build` at the paper's scale (issue: building the morphable model): the 35 expression
# scans plus P identities, P = 50, 100, 200, each from an empty work folder, on all cores; prints wall
# time, CPU time and peak memory per P as a Markdown table for docs/PERFORMANCE.md.
#   bench/model_build_scale.sh DATASET [P...]     (DATASET: mm-synth --out DATASET --identities 200)
# KEEP=DIR keeps each build's model, summary and report (DIR/model-P.h5, log-P.txt, report-P.json).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bin=${BIN:-$root/build/bin}
data=${1:?usage: bench/model_build_scale.sh DATASET [P...]}
shift
sizes=("$@")
[ ${#sizes[@]} -gt 0 ] || sizes=(50 100 200)
scratch=$(mktemp -d)
trap 'rm -rf "$scratch"' EXIT
echo "| identities | scans | wall (s) | CPU (s) | peak memory (MB) |"
echo "|---|---|---|---|---|"
for p in "${sizes[@]}"; do
  work="$scratch/work-$p"
  start=$(date +%s.%N)
  times_before=$(awk '{print $14+$15+$16+$17}' /proc/$$/stat)
  "$bin/mm-build" "$data" -o "$scratch/model-$p.h5" --work "$work" --max-identities "$p" --no-previews --quiet \
      > "$scratch/log-$p.txt" 2>&1
  end=$(date +%s.%N)
  # CPU time of the finished child: the shell's cutime + cstime grew by it (clock ticks of 1/100 s).
  cpu=$(awk -v b="$times_before" '{printf "%.0f", ($14+$15+$16+$17-b)/100}' /proc/$$/stat)
  peak=$(sed -n 's/^peak memory: \([0-9]*\) MB/\1/p' "$scratch/log-$p.txt")
  printf "| %d | %d | %s | %s | %s |\n" "$p" $((35 + p)) "$(awk -v a="$start" -v b="$end" 'BEGIN{printf "%.0f", b-a}')" "$cpu" "$peak"
  if [ -n "${KEEP:-}" ]; then
    mkdir -p "$KEEP"
    mv "$scratch/model-$p.h5" "$scratch/log-$p.txt" "$KEEP/"
    mv "$work/report.json" "$KEEP/report-$p.json"
  fi
  rm -rf "$work"
done
