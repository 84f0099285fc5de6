#!/usr/bin/env bash
# The glTF export in real clients (issue 19, item 3): not in .ci/run (the clients are 200 MB to download);
# install them with tools/install-deps.sh --clients. Steps:
#   1. the model: MODEL.h5 if given, else the ICT-FaceKit documentation model (bench/make_doc_model.cc; real
#      face geometry with labelled expressions such as jawOpen)
#   2. mm-export MODEL -o model.glb --identity-components 5, and mm-render with one camera: --mesh face.glb
#      (the mean face with the morph targets), the reference PNGs of the mean face and of --expression TARGET
#      (no anti-aliasing, black background: their masks are the face's pixel-centre coverage)
#   3. the Khronos glTF validator on both files: zero errors
#   4. headless Blender imports model.glb, prints its shape keys and vertex count, sets the shape key TARGET to
#      1 and renders a frame with the same camera (Cycles on the CPU)
#   5. the viewer page (tools/clients/viewer/: three.js' GLTFLoader, one slider per morph target) in headless
#      chromium: face.glb, the slider TARGET set to 1, a screenshot; its face mask against our render of the
#      same instance (IoU >= MIN_IOU), against Blender's render (IoU >= MIN_IOU), and what the target changes
#      against what it changes in our render (IoU of the mask differences from the mean face >= MIN_CHANGE_IOU)
# Usage: tools/check-clients.sh [MODEL.h5]
# Environment: BUILD_DIR (default build: mm-render, mm-export and mm_make_doc_model are built there when
#   missing), OUT (default BUILD_DIR/check-clients), TARGET (default jawOpen: an expression label of the
#   model), CAMERA (mm-render options, default a face turned 25 degrees), MIN_IOU (0.99), MIN_CHANGE_IOU (0.8),
#   SAVE_IMAGES=1 (copy the Blender render, the screenshots and our render to docs/images/gltf-*.png).
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
build_dir=${BUILD_DIR:-build}
out=${OUT:-$build_dir/check-clients}
target=${TARGET:-jawOpen}
min_iou=${MIN_IOU:-0.99}
min_change_iou=${MIN_CHANGE_IOU:-0.8}
# mm-render's camera; the same numbers go to Blender and the page.
width=480 height=560 focal=1400 rotation=5,25,0 translation=0,-10,-1200
camera=(--width "$width" --height "$height" --focal "$focal" --pitch 5 --yaw 25 --roll 0 --translation "$translation")
clients=tools/clients

start_s=$(date +%s)
step() { printf '\n== check-clients [%d s]: %s\n' $(($(date +%s) - start_s)) "$*"; }
fail() {
  echo "check-clients: $*" >&2
  exit 1
}

for program in blender chromium node; do
  command -v "$program" >/dev/null || fail "$program not found (tools/install-deps.sh --clients)"
done
[ -d "$clients/node_modules/three" ] && [ -d "$clients/node_modules/playwright-core" ] &&
  [ -d "$clients/node_modules/gltf-validator" ] || fail "$clients/node_modules incomplete (tools/install-deps.sh --clients)"

mkdir -p "$out"
needed=()
for t in mm-render mm-export mm_make_doc_model; do [ -x "$build_dir/bin/$t" ] || needed+=("$t"); done
if [ ${#needed[@]} -gt 0 ]; then
  step "build ${needed[*]}"
  [ -f "$build_dir/CMakeCache.txt" ] || cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
  cmake --build "$build_dir" -j "$(nproc)" --target "${needed[@]}" >"$out/build.log" 2>&1 ||
    fail "build failed (see $out/build.log)"
fi
bin="$build_dir/bin"

model=${1:-}
if [ -z "$model" ]; then
  step "the documentation model (ICT-FaceKit subset)"
  model="$out/ict-doc-model.h5"
  "$bin/mm_make_doc_model" "$model"
fi
[ -f "$model" ] || fail "$model: no such file"

step "mm-export and mm-render"
"$bin/mm-export" "$model" -o "$out/model.glb" --identity-components 5
"$bin/mm-render" "$model" "${camera[@]}" --mesh "$out/face.glb" -o "$out/mean.png" --antialias 1
"$bin/mm-render" "$model" "${camera[@]}" --expression "$target" -o "$out/ours-$target.png" --antialias 1
"$bin/mm-render" "$model" "${camera[@]}" --expression "$target" -o "$out/ours-$target-aa.png"

step "Khronos glTF validator"
node "$clients/validate.mjs" "$out/model.glb" "$out/face.glb"

step "Blender: import model.glb, shape key $target = 1, render"
blender -b --factory-startup --python-exit-code 1 --python "$clients/blender-check.py" -- \
  --model "$out/model.glb" --output "$out/blender-$target.png" --width "$width" --height "$height" \
  --focal "$focal" --rotation "$rotation" --translation "$translation" --target "$target" --weight 1 \
  --samples 32 >"$out/blender.log" 2>&1 || { tail -20 "$out/blender.log" >&2; fail "Blender failed (see $out/blender.log)"; }
grep '^blender-check:' "$out/blender.log"

step "three.js viewer in chromium: face.glb, slider $target = 1, screenshot, masks"
node "$clients/browser-check.mjs" --model "$out/face.glb" --screenshot "$out/threejs-$target.png" \
  --width "$width" --height "$height" --focal "$focal" --rotation "$rotation" --translation "$translation" \
  --target "$target" --weight 1 --reference "$out/ours-$target.png" --reference "$out/blender-$target.png" \
  --base "$out/mean.png" --min-iou "$min_iou" --min-change-iou "$min_change_iou" --page "$out/viewer-page.png"

if [ "${SAVE_IMAGES:-0}" = 1 ]; then
  cp "$out/blender-$target.png" "docs/images/gltf-blender-$target.png"
  cp "$out/threejs-$target.png" "docs/images/gltf-threejs-$target.png"
  cp "$out/ours-$target-aa.png" "docs/images/gltf-mm-render-$target.png"
  cp "$out/viewer-page.png" "docs/images/gltf-threejs-viewer.png"
  echo "check-clients: copied the pictures to docs/images/gltf-*-$target.png"
fi
step "done: every check passed (files in $out)"
