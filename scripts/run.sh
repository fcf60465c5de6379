#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs avmap on its
# embedded default. Usage: scripts/run.sh [DATA_DIR]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/scripts/install-deps.sh"
bash "$root/scripts/build.sh" native -DAVMAP_BUILD_TESTS=OFF -DAVMAP_BUILD_BENCH=OFF
if [[ $# -ge 1 && -n "$1" ]]; then
  echo "run: the real-corpus study is not implemented yet; running the engine demo instead of reading $1"
fi
"$root/build/apps/avmap" demo
