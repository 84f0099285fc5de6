#!/usr/bin/env bash
# Fetches the real inputs (shared/docs/real-inputs.md) from Debian packages without installing them:
# `apt-get download PKG` into a temporary folder, `dpkg -x`, and only the files we need are copied out
# under stable names. No root needed; nothing is installed system-wide.
#
#   tools/fetch-real-inputs.sh [DIR]      DIR defaults to out/real-inputs under the repository root
#
# DIR then holds: mona.png, astronaut.png, grace_hopper.jpg, Marie_Curie.jpg (grey), solvay_1927.png (a
# grey group photo with many small faces), movie.avi (a talking-head clip), backgrounds/ (photographs
# without faces, for the backgrounds of synthetic test renders) and MANIFEST.tsv (file, package, version,
# path inside the package). Idempotent: a file already present is kept, and a package whose files are all
# present is not downloaded. Exit 0 when every file is present; on failure one line on stderr, exit 1.
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
dir=${1:-$root/out/real-inputs}

die() {
  echo "fetch-real-inputs: $*" >&2
  exit 1
}

# package|path inside the package|name under DIR
files=(
  "node-opencv|usr/share/doc/node-opencv/examples/files/mona.png|mona.png"
  "python3-skimage|usr/lib/python3/dist-packages/skimage/data/astronaut.png|astronaut.png"
  "python-matplotlib-data|usr/share/matplotlib/mpl-data/sample_data/grace_hopper.jpg|grace_hopper.jpg"
  "python-xraylarch-doc|usr/share/doc/python-xraylarch-doc/examples/xraytable/images/Marie_Curie.jpg|Marie_Curie.jpg"
  "visp-images-data|usr/share/visp-images-data/ViSP-images/faces/1280px-Solvay_conference_1927.png|solvay_1927.png"
  "kphotoalbum|usr/share/kphotoalbum/demo/movie.avi|movie.avi"
)
# Backgrounds: scikit-image's sample photographs that show no face (its cat, chelsea.png, and its
# cameraman, camera.png, are left out on purpose).
for f in coffee.png rocket.jpg motorcycle_left.png hubble_deep_field.jpg brick.png grass.png gravel.png; do
  files+=("python3-skimage|usr/lib/python3/dist-packages/skimage/data/$f|backgrounds/$f")
done

# The packages that still have a missing file, in first-seen order.
packages=()
for entry in "${files[@]}"; do
  IFS='|' read -r pkg _ name <<<"$entry"
  [ -s "$dir/$name" ] && continue
  [[ " ${packages[*]} " == *" $pkg "* ]] || packages+=("$pkg")
done
if [ ${#packages[@]} -eq 0 ]; then
  echo "fetch-real-inputs: all ${#files[@]} files present in $dir"
  exit 0
fi

for tool in apt-get dpkg dpkg-deb; do
  command -v "$tool" >/dev/null || die "$tool not found: expected a Debian system"
done
mkdir -p "$dir/backgrounds" 2>/dev/null || die "$dir: cannot create the folder"
work=$(mktemp -d "${TMPDIR:-/tmp}/fetch-real-inputs.XXXXXX") || die "cannot create a temporary folder"
trap 'rm -rf "$work"' EXIT
# apt-get download runs its fetcher as the _apt user when started as root: let it write here.
chmod 755 "$work"
if [ "$(id -u)" -eq 0 ] && id _apt >/dev/null 2>&1; then chown _apt "$work" 2>/dev/null || true; fi

manifest="$dir/MANIFEST.tsv"
[ -s "$manifest" ] || printf 'file\tpackage\tversion\tpath in package\n' >"$manifest"

for pkg in "${packages[@]}"; do
  size=$(apt-cache show --no-all-versions "$pkg" 2>/dev/null | sed -n 's/^Size: //p' | head -1 || true)
  [ -n "$size" ] || die "$pkg: expected a Debian package known to apt, found none (run apt-get update first)"
  echo "fetch-real-inputs: downloading $pkg ($((size / 1000000)) MB)"
  log="$work/$pkg.log"
  (cd "$work" && apt-get download -q "$pkg") >"$log" 2>&1 ||
    die "$pkg: apt-get download failed: $(grep -m1 '^E:' "$log" || tail -1 "$log")"
  deb=$(ls "$work/${pkg}"_*.deb 2>/dev/null | head -1)
  [ -n "$deb" ] || die "$pkg: apt-get download left no .deb in $work"
  version=$(dpkg-deb -f "$deb" Version)
  tree="$work/$pkg"
  dpkg -x "$deb" "$tree" || die "$deb: dpkg -x failed"
  for entry in "${files[@]}"; do
    IFS='|' read -r p path name <<<"$entry"
    [ "$p" = "$pkg" ] || continue
    [ -s "$dir/$name" ] && continue
    [ -s "$tree/$path" ] || die "$pkg $version: $path: expected the file in the package, found none"
    # Copy, then rename: no half-written file under the final name.
    cp "$tree/$path" "$dir/$name.part" && mv -f "$dir/$name.part" "$dir/$name" || die "$dir/$name: cannot write"
    { awk -F '\t' -v n="$name" '$1 != n' "$manifest"; printf '%s\t%s\t%s\t%s\n' "$name" "$pkg" "$version" "$path"; } \
      >"$manifest.part" && mv -f "$manifest.part" "$manifest"
    echo "fetch-real-inputs:   $name ($(stat -c %s "$dir/$name") bytes)"
  done
  rm -rf "$tree" "$deb"
done
echo "fetch-real-inputs: all ${#files[@]} files present in $dir"
