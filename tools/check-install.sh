#!/usr/bin/env bash
# The toolkit as a downstream user gets it: installs a build into a temporary prefix and uses it from
# there alone (issue 19, item 1). .ci/run calls it after the tests, on their build folder (installing only
# copies; nothing is rebuilt).
#   1. cmake --install BUILD_DIR --prefix PREFIX (a fresh temporary folder)
#   2. every installed header compiles on its own against the prefix (through the CMake package), and no
#      installed header includes a third-party header other than Eigen's, OpenCV's and nlohmann-json's
#   3. examples/downstream (copied out of the source tree) configured with CMAKE_PREFIX_PATH=PREFIX only,
#      built, run on data-samples/models/tiny-reanimate-1.0.h5: its PNGs exist and are not blank
#   4. a one-file program compiled and linked with pkg-config's flags for reanimate.pc, and run
#   5. the installed tools answer --version, and their bash completions and man pages are installed
#   6. the Python module imported from the prefix alone (PYTHONPATH=PREFIX/lib/python3/dist-packages) runs
#      examples/python/render_face.py (when the build has it: MM_BUILD_PYTHON)
# Options (environment): BUILD_DIR (default build; configured and built when it has no CMakeCache.txt,
#   with CMAKE_ARGS added, e.g. CMAKE_ARGS=-DBUILD_SHARED_LIBS=ON), JOBS (default: all cores),
#   KEEP=1 (keep the temporary folder and print it).
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
build_dir=${BUILD_DIR:-build}
jobs=${JOBS:-$(nproc)}
model="$root/data-samples/models/tiny-reanimate-1.0.h5"
tools=(mm-inspect mm-render mm-export mm-fit mm-reanimate mm-synth mm-build mm-analyze mm-speech mm-track)

start_s=$(date +%s)
step() { printf '\n== check-install [%d s]: %s\n' $(($(date +%s) - start_s)) "$*"; }
fail() {
  echo "check-install: $*" >&2
  exit 1
}

scratch=$(mktemp -d "${TMPDIR:-/tmp}/reanimate-install.XXXXXX")
if [ "${KEEP:-0}" = 1 ]; then
  trap 'echo "check-install: kept $scratch"' EXIT
else
  trap 'rm -rf "$scratch"' EXIT
fi
prefix="$scratch/prefix"

if [ ! -f "$build_dir/CMakeCache.txt" ]; then
  step "configure $build_dir (no tests, no benchmarks)"
  # shellcheck disable=SC2086  # CMAKE_ARGS is a list of arguments
  cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMM_BUILD_TESTS=OFF -DMM_BUILD_BENCH=OFF \
    ${CMAKE_ARGS:-} >/dev/null
fi
step "build what is installed ($build_dir; nothing to do after a full build)"
python_module=0
grep -q '^MM_BUILD_PYTHON:BOOL=ON' "$build_dir/CMakeCache.txt" && python_module=1
targets=("${tools[@]}")
[ "$python_module" = 1 ] && targets+=(reanimate)
cmake --build "$build_dir" -j "$jobs" --target "${targets[@]}" >"$scratch/build.log" 2>&1 ||
  { tail -30 "$scratch/build.log"; fail "the build of $build_dir failed"; }

step "install into $prefix"
t0=$(date +%s.%N)
cmake --install "$build_dir" --prefix "$prefix" >"$scratch/install.log"
t1=$(date +%s.%N)
printf 'installed %d files (%s) in %.1f s\n' "$(find "$prefix" -type f | wc -l)" "$(du -sh "$prefix" | cut -f1)" \
  "$(awk -v a="$t0" -v b="$t1" 'BEGIN { print b - a }')"
for d in bin include/reanimate/formats include/reanimate/runtime lib/cmake/reanimate share/bash-completion/completions; do
  [ -d "$prefix/$d" ] || fail "$prefix/$d is missing"
done
pc=$(find "$prefix" -name reanimate.pc | head -1)
[ -n "$pc" ] || fail "no reanimate.pc installed"

step "installed headers: third-party includes (only Eigen, OpenCV and nlohmann-json may appear)"
headers=()
while IFS= read -r h; do headers+=("${h#"$prefix"/include/reanimate/}"); done < <(find "$prefix/include/reanimate" -name '*.h' | sort)
leaks=0
for h in "${headers[@]}"; do
  third=$(grep -ho '^#include <[^>]*>' "$prefix/include/reanimate/$h" | sed 's/#include <\(.*\)>/\1/' |
    grep '[/.]' | grep -v '^sys/' || true)
  [ -z "$third" ] && continue
  bad=$(echo "$third" | grep -v '^Eigen/\|^opencv2/\|^nlohmann/' || true)
  if [ -n "$bad" ]; then
    echo "  $h: $(echo "$bad" | tr '\n' ' ')  <- not allowed"
    leaks=$((leaks + 1))
  fi
done
kinds=$(for h in "${headers[@]}"; do
  grep -ho '^#include <\(Eigen\|opencv2\|nlohmann\)/' "$prefix/include/reanimate/$h" | sort -u || true
done | sort | uniq -c | sed 's/#include <//; s/\/$//' | awk '{printf "%s in %d headers; ", $2, $1}')
echo "  ${#headers[@]} headers; ${kinds%; }"
[ "$leaks" = 0 ] || fail "$leaks installed header(s) include a dependency's headers beyond Eigen, OpenCV, nlohmann-json"

step "every installed header compiles alone against the prefix"
mkdir -p "$scratch/headers"
{
  echo "cmake_minimum_required(VERSION 3.16)"
  echo "project(reanimate_headers LANGUAGES CXX)"
  echo "set(CMAKE_CXX_STANDARD 17)"
  # Parsed and checked, no code generated (the time goes into Eigen's and OpenCV's headers).
  echo 'set(CMAKE_CXX_COMPILE_OBJECT "<CMAKE_CXX_COMPILER> <DEFINES> <INCLUDES> <FLAGS> -fsyntax-only <SOURCE> && touch <OBJECT>")'
  echo "find_package(reanimate 0.1 REQUIRED)"
  echo "add_library(headers OBJECT"
  for h in "${headers[@]}"; do
    f="h_$(echo "$h" | tr '/.' '__').cc"
    printf '#include "%s"\n#include "%s"  // twice: the include guard\n' "$h" "$h" >"$scratch/headers/$f"
    echo "  $f"
  done
  echo ")"
  echo "target_link_libraries(headers PRIVATE reanimate::runtime)"
  echo "target_compile_options(headers PRIVATE -Wall -Wextra -Werror)"
} >"$scratch/headers/CMakeLists.txt"
cmake -S "$scratch/headers" -B "$scratch/headers/build" -DCMAKE_PREFIX_PATH="$prefix" >"$scratch/headers.log" ||
  { cat "$scratch/headers.log"; fail "the header check does not configure against the prefix"; }
cmake --build "$scratch/headers/build" -j "$jobs" >>"$scratch/headers.log" 2>&1 ||
  { grep -m 20 'error' "$scratch/headers.log"; fail "installed headers do not compile alone"; }
echo "  ${#headers[@]} headers compiled (-fsyntax-only -Wall -Wextra -Werror)"

step "examples/downstream against the installed package alone"
cp -r examples/downstream "$scratch/downstream"
cmake -S "$scratch/downstream" -B "$scratch/downstream/build" -DCMAKE_PREFIX_PATH="$prefix" -DCMAKE_BUILD_TYPE=Release |
  grep 'reanimate' || true
cmake --build "$scratch/downstream/build" -j "$jobs" >"$scratch/downstream.log" 2>&1 ||
  { cat "$scratch/downstream.log"; fail "examples/downstream does not build against the prefix"; }
grep -q "$root" "$scratch/downstream/build/CMakeCache.txt" &&
  fail "examples/downstream's build names the source tree $root"
mkdir -p "$scratch/out"
"$scratch/downstream/build/reanimate-example" "$model" "$scratch/out"

# A PNG is not blank when its grey levels spread (ffmpeg decodes it; awk counts).
check_png() {
  [ -s "$1" ] || fail "$1 was not written"
  ffmpeg -v error -i "$1" -f rawvideo -pix_fmt gray - | od -An -v -tu1 |
    awk -v f="$(basename "$1")" '{ for (i = 1; i <= NF; i++) { n++; if ($i > 8) lit++; h[$i]++ } }
      END { levels = length(h); printf "  %s: %d pixels, %.1f%% not black, %d grey levels\n", f, n, 100 * lit / n, levels;
            exit !(n > 0 && lit > n / 50 && levels > 16) }' || fail "$1 is blank"
}
check_png "$scratch/out/random-face.png"
check_png "$scratch/out/fit-overlay.png"

step "a one-file program through pkg-config (reanimate.pc)"
cat >"$scratch/pc.cc" <<'EOF'
#include <iostream>

#include "formats/version.h"
#include "runtime/model/morphable_model.h"

int main(int argc, char** argv) {
  if (argc != 2) return 2;
  const mm::MorphableModel model = mm::MorphableModel::Load(argv[1]);
  std::cout << "reanimate " << mm::ToolkitVersion() << ": " << model.num_vertices() << " vertices\n";
  return model.num_vertices() > 0 ? 0 : 1;
}
EOF
PKG_CONFIG_PATH="$(dirname "$pc")${PKG_CONFIG_PATH:+:$PKG_CONFIG_PATH}"
export PKG_CONFIG_PATH
echo "  pkg-config --modversion reanimate: $(pkg-config --modversion reanimate)"
# shellcheck disable=SC2046  # pkg-config's flags are separate words
c++ "$scratch/pc.cc" -o "$scratch/pc" $(pkg-config --cflags --libs reanimate) -Wl,-rpath,"$(pkg-config --variable=libdir reanimate)" ||
  fail "the pkg-config program does not build"
"$scratch/pc" "$model" | sed 's/^/  /'

step "installed tools: --version and bash completions"
for t in "${tools[@]}"; do
  v=$("$prefix/bin/$t" --version)
  [[ $v =~ ^$t\ [0-9]+\.[0-9]+\.[0-9]+\ \(git\ ([0-9a-f]{40}(-dirty)?|unknown)\)$ ]] || fail "$t --version: \"$v\""
  c="$prefix/share/bash-completion/completions/$t"
  grep -q "complete .* $t\$" "$c" || fail "$c does not register a completion for $t"
  m="$prefix/share/man/man1/$t.1"
  grep -q "^\.TH $(echo "$t" | tr a-z A-Z) 1 " "$m" || fail "$m is not $t's man page"
done
if command -v groff >/dev/null; then
  for m in "$prefix"/share/man/man1/*.1; do
    warnings=$(groff -man -Tutf8 -ww -z "$m" 2>&1) || fail "groff cannot format $m"
    [ -z "$warnings" ] || fail "groff warns on $m: $warnings"
  done
  echo "  $(find "$prefix/share/man/man1" -name '*.1' | wc -l) man pages, formatted by groff without a warning"
fi
echo "  ${tools[*]}: $("$prefix/bin/mm-render" --version | cut -d' ' -f2-)"
# The completion works in bash: "mm-render --wid<TAB>" gives --width.
reply=$(bash -c "source '$prefix/share/bash-completion/completions/mm-render'
  COMP_WORDS=(mm-render --wid); COMP_CWORD=1; _mm_render; echo \"\${COMPREPLY[*]}\"")
[ "$reply" = "--width" ] || fail "completion of \"mm-render --wid\" gave \"$reply\""
echo "  mm-render --wid<TAB>: $reply"

if [ "$python_module" = 1 ]; then
  step "the Python module from the prefix alone"
  site="$prefix/lib/python3/dist-packages"
  ls "$site"/reanimate*.so >/dev/null 2>&1 || fail "no Python module installed in $site"
  python=$(grep '^Python_EXECUTABLE:' "$build_dir/CMakeCache.txt" | cut -d= -f2 || true)
  (cd "$scratch" && PYTHONPATH="$site" "${python:-python3}" -c 'import reanimate, sys; sys.exit(0 if reanimate.__file__.startswith(sys.argv[1]) else 1)' "$site") ||
    fail "reanimate is not imported from $site"
  (cd "$scratch" && PYTHONPATH="$site" "${python:-python3}" "$root/examples/python/render_face.py" "$model" "$scratch/out/python-face.png") |
    sed 's/^/  /'
  check_png "$scratch/out/python-face.png"
fi

printf '\ncheck-install: OK in %d s\n' $(($(date +%s) - start_s))
