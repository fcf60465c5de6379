#!/usr/bin/env bash
# The whole test suite: installs what is missing, builds the native and the
# portable configuration, and runs every test in both.
# Usage: scripts/test.sh [DATA_DIR]   (DATA_DIR: the corpora, e.g. ../shared/data)
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
if [[ $# -ge 1 && -n "$1" ]]; then export AVMAP_DATA=$(cd "$1" && pwd); fi
bash "$root/scripts/install-deps.sh"
for flavour in native portable; do
  echo "== $flavour build"
  bash "$root/scripts/build.sh" "$flavour" -DAVMAP_BUILD_BENCH=ON
  dir=$root/build; [[ $flavour == portable ]] && dir=$root/build-portable
  echo "== $flavour tests"
  (cd "$dir" && ctest --output-on-failure -j "$(nproc)")
done
