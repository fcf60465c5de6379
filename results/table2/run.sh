#!/usr/bin/env bash
# Regenerates results/table2.md (Fu et al. 2005 Table II on this machine) and
# results/table2/comb48.md (the 150-dim COMB HMMI model with 48 states,
# trained to convergence). Takes ≈15–25 minutes on 2 cores.
# Usage: results/table2/run.sh   (after scripts/build.sh native; AVMAP_DATA as results/study)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
data=${AVMAP_DATA:-$root/../shared/data}
build=${AVMAP_BUILD:-$root/build}
cache=$build/feature-cache
"$build/bench/table2" --stem-e2va "$data/stem-e2va" --cache "$cache" --repetitions 3 -o "$here/table2.json"
/usr/bin/python3 "$here/make_table.py" "$here/table2.json" "$root/results/table2.md"
# COMB (150 dims with context) + 4 visual PCA components, HMMI, N = 48, M = 1, full covariance,
# relative log-likelihood change 1e-6 or 500 iterations; each speaker's training split.
for speaker in CXYF DPM; do
  "$build/apps/avmap" --json train --stem-e2va "$data/stem-e2va" --cache "$cache" --speaker "$speaker" --method hmmi \
    --features comb -N 48 -M 1 --cov full --iterations 500 --tol 1e-6 --seed 0 -o "$build/comb48_$speaker.npz" > "$here/comb48_$speaker.train.jsonl"
  for split in validation test; do
    "$build/apps/avmap" --json eval --model "$build/comb48_$speaker.npz" --stem-e2va "$data/stem-e2va" --cache "$cache" \
      --speaker "$speaker" --split "$split" > "$here/comb48_$speaker.$split.json"
  done
done
/usr/bin/python3 "$here/make_comb48.py" "$here" > "$here/comb48.md.new" && mv "$here/comb48.md.new" "$here/comb48.md"
echo "wrote $root/results/table2.md and $here/comb48.md"
