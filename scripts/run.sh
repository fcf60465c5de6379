#!/usr/bin/env bash
# The main job: installs what is missing, builds, and runs avmap on its
# embedded default. Usage: scripts/run.sh [DATA_DIR]
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/scripts/install-deps.sh"
bash "$root/scripts/build.sh" native -DAVMAP_BUILD_TESTS=OFF -DAVMAP_BUILD_BENCH=OFF
avmap=$root/build/apps/avmap
# avmap on PATH: installed into /usr/local/bin where this user may write there (root), else the line to add.
if [[ -w /usr/local/bin ]]; then
  cmake --install "$root/build" --component cli --prefix /usr/local > /dev/null
  echo "run: installed avmap as /usr/local/bin/avmap ($(/usr/local/bin/avmap --version))"
else
  echo "run: avmap is $avmap; put it on PATH with: export PATH=\"$root/build/apps:\$PATH\" (or sudo cmake --install $root/build)"
fi
if [[ $# -ge 1 && -n "$1" ]]; then
  # A small version of the STEM-E2VA study (results/study/ has the full one): the paper's three mappers and lms-mlpg with
  # LPC, MFCC and LDA features, N ∈ {8, 24}, each speaker separately; N chosen on validation.
  data=$1
  [[ -d $data/stem-e2va ]] || { echo "run: no STEM-E2VA corpus under $data (expected $data/stem-e2va)" >&2; exit 1; }
  out=$root/build/study
  mkdir -p "$out"
  "$avmap" sweep --stem-e2va "$data/stem-e2va" --cache "$root/build/feature-cache" --method rhmm,lms,hmmi,lms-mlpg \
    --features lpc,mfcc,lda -N 8,24 -o "$out/sweep.csv"
  /usr/bin/python3 "$root/results/study/report.py" "$out/sweep.csv" "$out" summary
  echo "run: rows in $out/sweep.csv; the full study: results/study/*.sh"
  exit 0
fi
# The paper's synthetic experiment (§III): table on stdout, numbers and figures in build/synthetic/.
out=$root/build/synthetic
"$avmap" synthetic --out "$out"
/usr/bin/python3 "$root/results/synthetic/plot.py" "$out"
