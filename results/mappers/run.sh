#!/usr/bin/env bash
# Regenerates results/mappers/README.md: synthesis time of the three mappers
# for the model sizes of Fu et al. 2005 Table II, next to the paper's seconds.
# Usage: results/mappers/run.sh   (after scripts/build.sh native)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
dest=${AVMAP_OUT:-$here}   # AVMAP_OUT=DIR: write the results there instead of into the repository
mkdir -p "$dest"
build=${AVMAP_BUILD:-$here/../../build}
"$build/bench/bench_mappers" --benchmark_format=json --benchmark_repetitions=5 \
  --benchmark_report_aggregates_only=true > "$dest/synthesis.json"
python3 "$here/make_table.py" "$dest/synthesis.json" > "$dest/README.md.new"
mv "$dest/README.md.new" "$dest/README.md"
echo "wrote $dest/README.md"
