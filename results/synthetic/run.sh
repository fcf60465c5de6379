#!/usr/bin/env bash
# Regenerates results/synthetic/: table.md, synthetic.json and the figures.
# Usage: results/synthetic/run.sh   (after scripts/build.sh native)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
build=${AVMAP_BUILD:-$here/../../build}
"$build/apps/avmap" synthetic --out "$here"
/usr/bin/python3 "$here/plot.py" "$here"
