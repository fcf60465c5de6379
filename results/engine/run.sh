#!/usr/bin/env bash
# Regenerates results/engine/README.md: the engine benchmarks (bench_kernels,
# bench_hmm) with 5 repetitions each, medians, next to the same run's GEMM.
# Usage: results/engine/run.sh   (after scripts/build.sh native)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
dest=${AVMAP_OUT:-$here}   # AVMAP_OUT=DIR: write the results there instead of into the repository
mkdir -p "$dest"
build=${AVMAP_BUILD:-$here/../../build}
reps=${REPETITIONS:-5}
out=$(mktemp -d)
common=(--benchmark_format=json --benchmark_repetitions="$reps" --benchmark_report_aggregates_only=true)
"$build/bench/bench_kernels" "${common[@]}" --benchmark_min_time=0.2 > "$out/kernels.json"
"$build/bench/bench_hmm" "${common[@]}" --benchmark_min_time=0.5 > "$out/hmm.json"
"$build/bench/precision_deviation" 10 > "$out/precision.json"
cp "$out/kernels.json" "$out/hmm.json" "$out/precision.json" "$dest/"
python3 "$here/make_table.py" --precision "$dest/precision.json" > "$dest/precision.md"
python3 "$here/make_table.py" "$dest/kernels.json" "$dest/hmm.json" > "$dest/README.md.new"
mv "$dest/README.md.new" "$dest/README.md"
echo "wrote $dest/README.md"
