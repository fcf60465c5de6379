#!/usr/bin/env bash
# Bounded densities (TrainingOptions::bounded_densities, hmm/include/avmap/hmm/density_bound.hpp):
#  1. bench_hmm's exact and bounded Baum-Welch iterations at N = 48 (d = 14, 40, 154), 5 repetitions, medians;
#  2. with a data folder: hmm fit on the real COMB features (d = 150) of speaker CXYF, N = 48, 15 iterations,
#     exact and bounded, iteration by iteration.
# Writes bounded.json, fit_exact.jsonl, fit_bounded.jsonl and bounded.md here.
# Usage: results/engine/bounded.sh [DATA]   (after scripts/build.sh native)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
dest=${AVMAP_OUT:-$here}
mkdir -p "$dest"
build=${AVMAP_BUILD:-$here/../../build}
data=${1:-}
reps=${REPETITIONS:-5}
"$build/bench/bench_hmm" --benchmark_filter='baum_welch_iteration(_bounded)?/d:(14|40|154)/N:48/M:(1|8)/' \
  --benchmark_repetitions="$reps" --benchmark_report_aggregates_only=true --benchmark_format=json > "$dest/bounded.json"
if [ -n "$data" ]; then
  work=$(mktemp -d)
  trap 'rm -rf "$work"' EXIT
  PYTHONPATH="$build/python" /usr/bin/python3 - "$data" "$work/comb.npz" <<'PY'
import sys, numpy as np, avmap.corpus as corpus
utterances = corpus.read(stem_e2va=f"{sys.argv[1]}/stem-e2va", speakers=("CXYF",), features="comb", context=True)
x = [u["audio"] for u in utterances]
np.savez(sys.argv[2], X=np.concatenate(x), lengths=np.array([len(a) for a in x]))
PY
  for mode in exact bounded; do
    flag=(); [ "$mode" = bounded ] && flag=(--bounded-densities)
    "$build/apps/avmap" --json hmm fit --data "$work/comb.npz" -N 48 --iterations 15 --tol 0 "${flag[@]}" -o "$work/$mode.npz" \
      | grep '"iteration"' | grep -v '"converged"' > "$dest/fit_$mode.jsonl"
  done
fi
/usr/bin/python3 "$here/make_table.py" --bounded "$dest/bounded.json" ${data:+"$dest/fit_exact.jsonl" "$dest/fit_bounded.jsonl"} > "$dest/bounded.md"
echo "wrote $dest/bounded.md"
