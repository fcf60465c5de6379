#!/usr/bin/env bash
# Regenerates results/table2/comb48.md: the 150-dim COMB HMMI model with 48
# states that the paper could not train to convergence in a week, trained to
# convergence on each STEM-E2VA speaker, with its Table I row.
# Usage: results/table2/comb48.sh   (after scripts/build.sh native; AVMAP_DATA as results/study)
here=$(cd "$(dirname "$0")" && pwd)
dest=${AVMAP_OUT:-$here}   # AVMAP_OUT=DIR: write the results there instead of into the repository
mkdir -p "$dest"
source "$here/../common.sh"
# COMB (150 dims with context) + 4 visual PCA components, HMMI, N = 48, M = 1, full covariance,
# relative log-likelihood change 1e-6 or 500 iterations; each speaker's training split.
for speaker in CXYF DPM; do
  "$avmap" --json train --stem-e2va "$data/stem-e2va" --cache "$cache" --speaker "$speaker" --method hmmi \
    --features comb -N 48 -M 1 --cov full --iterations 500 --tol 1e-6 --seed 0 -o "$build/comb48_$speaker.npz" > "$dest/comb48_$speaker.train.jsonl"
  for split in validation test; do
    "$avmap" --json eval --model "$build/comb48_$speaker.npz" --stem-e2va "$data/stem-e2va" --cache "$cache" \
      --speaker "$speaker" --split "$split" > "$dest/comb48_$speaker.$split.json"
  done
done
/usr/bin/python3 "$here/make_comb48.py" "$dest" > "$dest/comb48.md.new" && mv "$dest/comb48.md.new" "$dest/comb48.md"
echo "wrote $dest/comb48.md"
