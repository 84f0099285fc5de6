#!/usr/bin/env bash
# tools/lint.sh [format|tidy|all]: the code checks the team keeps clean.
#   format  every C++ file of ours matches .clang-format (clang-format 14 --dry-run --Werror); .ci/run runs it
#   tidy    clang-tidy with .clang-tidy on every .cc of ours (needs BUILD_DIR/compile_commands.json; slow:
#           about 10 s of CPU per file)
#   fix     rewrite every file with clang-format
# Options (environment): BUILD_DIR (default build), JOBS (default: all cores).
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
build_dir=${BUILD_DIR:-build}
jobs=${JOBS:-$(nproc)}

sources() { git ls-files '*.cc' '*.h' | grep -E '^(formats|builder|runtime|tools|tests|bench|examples|fuzz)/'; }

check_format() {
  command -v clang-format >/dev/null || { echo "lint: clang-format not found (Debian package clang-format)" >&2; exit 1; }
  if sources | xargs clang-format --dry-run --Werror 2>/tmp/mm-lint-format.$$; then
    echo "lint: $(sources | wc -l) files match .clang-format"
    rm -f /tmp/mm-lint-format.$$
  else
    grep -E '^[^ ].*: error:' /tmp/mm-lint-format.$$ | cut -d: -f1 | sort -u | sed 's/^/lint: not formatted: /' >&2
    echo "lint: run tools/lint.sh fix" >&2
    rm -f /tmp/mm-lint-format.$$
    exit 1
  fi
}

check_tidy() {
  [ -f "$build_dir/compile_commands.json" ] || { echo "lint: no $build_dir/compile_commands.json (configure first)" >&2; exit 1; }
  sources | grep '\.cc$' | xargs -P "$jobs" -n 4 clang-tidy -p "$build_dir" --quiet
  echo "lint: clang-tidy clean"
}

case "${1:-all}" in
  format) check_format ;;
  tidy) check_tidy ;;
  fix) sources | xargs clang-format -i; echo "lint: formatted $(sources | wc -l) files" ;;
  all) check_format; check_tidy ;;
  *) sed -n '2,8p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//' >&2; exit 2 ;;
esac
