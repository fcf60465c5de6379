#!/usr/bin/env bash
# Configures and builds avmap. Usage: scripts/build.sh [native|portable] [extra cmake args...]
# native (default): -march=native, in build/; portable: baseline x86-64, in build-portable/.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
flavour=${1:-native}
shift || true
case "$flavour" in
  native) dir=$root/build; native=ON ;;
  portable) dir=$root/build-portable; native=OFF ;;
  *) echo "build.sh: unknown flavour '$flavour' (native or portable)" >&2; exit 2 ;;
esac
cmake -S "$root" -B "$dir" -DCMAKE_BUILD_TYPE=Release -DAVMAP_NATIVE=$native "$@" > "$dir.configure.log" 2>&1 ||
  { cat "$dir.configure.log"; exit 1; }
cmake --build "$dir" -j "$(nproc)"
