#!/usr/bin/env bash
# Installs every dependency of the toolkit from Debian 12 packages. Idempotent: when every package is
# already installed it does nothing (no network access, no root needed).
#   tools/install-deps.sh          the packages of the build and the tests (what CI needs)
#   tools/install-deps.sh --fuzz   also clang and libFuzzer, for the fuzz harnesses (docs/FUZZING.md)
#   tools/install-deps.sh --slurm  also Slurm and munge, for tools/check-slurm.sh (docs/CLUSTER.md)
#   tools/install-deps.sh --node-clients
#                                  the npm packages of tools/clients/ (the Khronos glTF validator, three.js,
#                                  playwright-core; 36 MB, `npm ci` with the machine's Node.js >= 20): the
#                                  glTF export test then also runs the validator
#   tools/install-deps.sh --clients
#                                  those and Debian's blender and chromium, for tools/check-clients.sh
set -euo pipefail

fuzz=0
slurm=0
node_clients=0
clients=0
for arg in "$@"; do
  case "$arg" in
    --fuzz) fuzz=1 ;;
    --slurm) slurm=1 ;;
    --node-clients) node_clients=1 ;;
    --clients) clients=1; node_clients=1 ;;
    *) echo "install-deps: unknown option $arg (use --fuzz, --slurm, --node-clients, --clients or nothing)" >&2; exit 2 ;;
  esac
done

# The npm packages of tools/clients/ at the versions of its package-lock.json (after the Debian packages).
install_node_clients() {
  [ "$node_clients" -eq 1 ] || return 0
  local dir
  dir="$(cd "$(dirname "$0")" && pwd)/clients"
  command -v node >/dev/null && command -v npm >/dev/null ||
    { echo "install-deps: --node-clients needs Node.js >= 20 with npm (the machine's, not Debian 12's 18)" >&2; exit 1; }
  if [ -d "$dir/node_modules/gltf-validator" ] && [ -d "$dir/node_modules/three" ] &&
     [ -d "$dir/node_modules/playwright-core" ] && [ "$dir/node_modules/.package-lock.json" -nt "$dir/package-lock.json" ]; then
    echo "install-deps: the npm packages of tools/clients are installed"
    return 0
  fi
  echo "install-deps: npm ci in tools/clients"
  (cd "$dir" && npm ci --no-audit --no-fund --loglevel=error)
}

packages=(
  build-essential cmake pkg-config git clang-format
  libeigen3-dev libspectra-dev libopenmesh-dev libcgal-dev libopenexr-dev libopencv-dev
  libhdf5-dev hdf5-tools nlohmann-json3-dev
  libcli11-dev libtbb-dev
  libgtest-dev libgmock-dev libbenchmark-dev
  libosmesa6-dev
  libdlib-dev libdlib-data
  libespeak-ng-dev libpocketsphinx-dev libsphinxbase-dev pocketsphinx-en-us ffmpeg
  python3-dev pybind11-dev python3-numpy python3-pytest
  groff-base
)
# Optional: the libFuzzer harnesses of fuzz/ (not built by CI).
if [ "$fuzz" -eq 1 ]; then
  packages+=(clang libfuzzer-14-dev)
fi
# Optional: Slurm and munge for tools/check-slurm.sh. The script does not use the system's services (which
# the packages enable where an init system runs): it starts daemons of its own, in a temporary folder.
if [ "$slurm" -eq 1 ]; then
  packages+=(slurm-wlm munge)
fi
# Optional: the real glTF clients of tools/check-clients.sh (not run by CI: 200 MB to download, 760 MB installed).
if [ "$clients" -eq 1 ]; then
  packages+=(blender chromium)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} Debian packages are installed"
  install_node_clients
  exit 0
fi

echo "install-deps: installing ${#missing[@]} Debian packages: ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  command -v sudo >/dev/null || { echo "install-deps: need root (or sudo) to install: ${missing[*]}" >&2; exit 1; }
  SUDO="sudo"
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -q
$SUDO apt-get install -y -q --no-install-recommends "${missing[@]}"
install_node_clients
echo "install-deps: done"
