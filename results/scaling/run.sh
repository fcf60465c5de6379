#!/usr/bin/env bash
# The scaling study (issue 13, bullet 6): time per Baum-Welch iteration and per
# phase against T, N, M and d (one at a time around T = 43,200, d = 14, N = 24,
# M = 1, one thread) and against threads (d = 40, N = 24, M = 4), medians of 3
# repetitions beside the same run's GEMM rate (bench/bench_scaling.cpp);
# log-log fits of each phase's exponent beside the cost model's; figures as PNG.
# Peak memory: results/memory/ (run.sh there). About 3 minutes on 2 cores.
# Usage: results/scaling/run.sh   (after scripts/build.sh native)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
dest=${AVMAP_OUT:-$here}   # AVMAP_OUT=DIR: write the results there instead of into the repository
mkdir -p "$dest"
build=${AVMAP_BUILD:-$here/../../build}
bench=$build/bench/bench_scaling
[[ -x $bench ]] || { echo "scaling: $bench not built; run scripts/build.sh native" >&2; exit 1; }
"$bench" --benchmark_repetitions=3 --benchmark_report_aggregates_only=true --benchmark_format=json > "$dest/scaling.json.tmp"
mv "$dest/scaling.json.tmp" "$dest/scaling.json"
/usr/bin/python3 "$here/make_figures.py" "$dest/scaling.json" "$dest"
