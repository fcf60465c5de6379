#!/usr/bin/env bash
# Installs the Debian 12 packages avmap needs, only those that are missing.
# Used by both README commands and by .ci/run. With --tests (scripts/test.sh)
# also what only the tests use: Debian's chromium, Node.js and npm where no
# node is installed, and playwright-core from the npm registry
# (tests/browser/package-lock.json) in tests/browser/node_modules.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
tests=0
[[ ${1:-} == --tests ]] && tests=1

packages=(
  build-essential cmake pkg-config
  clang libclang-rt-14-dev
  libopenmpi-dev openmpi-bin
  libeigen3-dev libtbb-dev libxsimd-dev
  catch2 libbenchmark-dev
  libfmt-dev libcli11-dev nlohmann-json3-dev
  libzip-dev zlib1g-dev
  libsndfile1-dev libsoxr-dev libmatio-dev
  sptk pocketsphinx-testdata
  python3 python3-numpy python3-matplotlib python3-sklearn
  python3-dev pybind11-dev python3-pytest python3-venv python3-pip python3-setuptools python3-wheel
  ffmpeg fonts-dejavu-core
  python3-aiohttp
)
if ((tests)); then
  packages+=(chromium)
  command -v node > /dev/null || packages+=(nodejs npm)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]})); then
  echo "install-deps: installing ${missing[*]}"
  sudo_cmd=()
  if [[ $(id -u) -ne 0 ]]; then sudo_cmd=(sudo); fi
  export DEBIAN_FRONTEND=noninteractive
  "${sudo_cmd[@]}" apt-get update -qq
  "${sudo_cmd[@]}" apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi

# The browser test's driver: playwright-core, at the version the lock file names, driving Debian's chromium.
if ((tests)) && [[ ! -f $root/tests/browser/node_modules/playwright-core/package.json ]]; then
  echo "install-deps: installing playwright-core (npm) in tests/browser"
  (cd "$root/tests/browser" && npm ci --no-audit --no-fund --loglevel=error > /dev/null)
fi
