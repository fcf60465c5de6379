#!/usr/bin/env bash
# Regenerates results/python/: avmap.hmm against hmmlearn 0.3.3 (the peer in ../shared/peers) and pomegranate 0.14.8
# (Debian's python3-pomegranate) on the same data and initial model, d = 14, 40, 154, one thread and all cores
# (bench/python/head_to_head.py). About ten minutes on 2 cores (hmmlearn at d = 154 takes most of it).
# Usage: results/python/run.sh   (after scripts/build.sh native; AVMAP_OUT=DIR writes elsewhere)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
dest=${AVMAP_OUT:-$here}   # AVMAP_OUT=DIR: write the results there instead of into the repository
mkdir -p "$dest"
build=${AVMAP_BUILD:-$here/../../build}
PYTHONPATH=$build/python /usr/bin/python3 "$here/../../bench/python/head_to_head.py" -o "$dest/runs.jsonl.new"
mv "$dest/runs.jsonl.new" "$dest/runs.jsonl"
/usr/bin/python3 "$here/make_table.py" "$dest/runs.jsonl" > "$dest/table.md"
echo "wrote $dest/table.md"
