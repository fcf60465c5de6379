#!/usr/bin/env bash
# Regenerates results/synthetic/: table.md, synthetic.json and the figures.
# Usage: results/synthetic/run.sh   (after scripts/build.sh native)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
dest=${AVMAP_OUT:-$here}   # AVMAP_OUT=DIR: write the results there instead of into the repository
mkdir -p "$dest"
build=${AVMAP_BUILD:-$here/../../build}
"$build/apps/avmap" synthetic --out "$dest"
/usr/bin/python3 "$here/plot.py" "$dest"
