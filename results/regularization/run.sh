#!/usr/bin/env bash
# Covariances that generalise (issue 14, SPEC 1.6): COMB (150 dims with
# context) and LDA (10) on both STEM-E2VA speakers, LMS-HMM and HMMI, N = 5…64, under HTK's
# vFloor (the default), the additive floor, the eigenvalue floor and
# shrinkage toward the diagonal; each regulariser picked on the validation
# split, reported on test. Writes results/regularization/sweep.csv (resumable)
# and tables.md. About 20 minutes on 2 cores.
# Usage: results/regularization/run.sh   (after scripts/build.sh native; AVMAP_DATA as results/common.sh)
source "$(cd "$(dirname "$0")" && pwd)/../common.sh"
here=$root/results/regularization
dest=${AVMAP_OUT:-$here}   # AVMAP_OUT=DIR: write the results there instead of into the repository
mkdir -p "$dest"
"$avmap" -q sweep --stem-e2va "$data/stem-e2va" --cache "$cache" --speaker CXYF,DPM --method lms,hmmi --features comb,lda \
  -N 5,12,24,48,64 \
  --cov full,full+additive:0.01,full+additive:0.1,full+eigen:0.01,full+eigen:0.05,full+shrink:0.001:100,full+shrink:0.001:1000 \
  -o "$dest/sweep.csv"
python3 "$here/make_tables.py" "$dest/sweep.csv" > "$dest/tables.md"
echo "wrote $dest/tables.md"
