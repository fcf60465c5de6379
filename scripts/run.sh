#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs avmap on its
# embedded default. Usage: scripts/run.sh [DATA_DIR]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/scripts/install-deps.sh"
bash "$root/scripts/build.sh" native -DAVMAP_BUILD_TESTS=OFF -DAVMAP_BUILD_BENCH=OFF
if [[ $# -ge 1 && -n "$1" ]]; then
  echo "run: the real-corpus study is not implemented yet; running the synthetic experiment instead of reading $1"
fi
# The paper's synthetic experiment (§III): table on stdout, numbers and figures in build/synthetic/.
out=$root/build/synthetic
"$root/build/apps/avmap" synthetic --out "$out"
/usr/bin/python3 "$root/results/synthetic/plot.py" "$out"
