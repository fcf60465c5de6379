#!/usr/bin/env bash
# Regenerates results/mappers/README.md: synthesis time of the three mappers
# for the model sizes of Fu et al. 2005 Table II, next to the paper's seconds.
# Usage: results/mappers/run.sh   (after scripts/build.sh native)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
build=${AVMAP_BUILD:-$here/../../build}
"$build/bench/bench_mappers" --benchmark_format=json --benchmark_repetitions=5 \
  --benchmark_report_aggregates_only=true > "$here/synthesis.json"
python3 "$here/make_table.py" "$here/synthesis.json" > "$here/README.md.new"
mv "$here/README.md.new" "$here/README.md"
echo "wrote $here/README.md"
