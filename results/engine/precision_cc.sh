#!/usr/bin/env bash
# Downstream effect of single-precision training densities: the same mapper
# trained with `--precision double` and `--precision single` on each
# STEM-E2VA speaker's train split, evaluated on its test split (the mean over the
# articulators MH, MW of eval's CC and NMSE). Writes precision_cc.md beside it.
# Usage: results/engine/precision_cc.sh DATA   (DATA: the shared data folder)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
dest=${AVMAP_OUT:-$here}   # AVMAP_OUT=DIR: write the results there instead of into the repository
mkdir -p "$dest"
root=$here/../..
avmap=${AVMAP:-$root/build/apps/avmap}
data=${1:?usage: precision_cc.sh DATA}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
{
  echo "# Single against double precision densities in training: test CC"
  echo
  echo "Regenerate with \`results/engine/precision_cc.sh DATA\`. Each mapper is trained twice from the same"
  echo "k-means start (\`avmap train --precision double|single\`; synthesis is double in both), then"
  echo "\`avmap eval\` on the speaker's test split. $(date -u +%F)."
  echo
  echo "| speaker | features | method | N | M | form | precision | iterations | train s | test CC (mean of MH, MW) | test NMSE (mean) |"
  echo "|---|---|---|---|---|---|---|---|---|---|---|"
  for speaker in DPM CXYF; do
    for cfg in "mfcc hmmi 24 2" "lpc lms 48 1" "lpc hmmi 24 4" "comb lms 24 1"; do
      set -- $cfg
      for precision in double single; do
        model=$work/$speaker-$1-$2-$precision.npz
        start=$(date +%s.%N)
        "$avmap" --json train --stem-e2va "$data/stem-e2va" --cache "$root/build/feature-cache" --speaker "$speaker" \
          --features "$1" --method "$2" -N "$3" -M "$4" --precision "$precision" -o "$model" > "$work/train.json"
        seconds=$(python3 -c "import time,sys; print(f'{time.time()-float(sys.argv[1]):.1f}')" "$start")
        iterations=$(tail -n 1 "$work/train.json" | python3 -c "import json,sys; print(json.loads(sys.stdin.read())['iterations'])")
        # The density form of the joint model's last iteration (single precision changes only natural-form components).
        form=$(grep '"density"' "$work/train.json" | tail -n 1 | python3 -c "import json,sys; print(json.loads(sys.stdin.read())['density'])")
        "$avmap" --json eval --model "$model" --stem-e2va "$data/stem-e2va" --cache "$root/build/feature-cache" \
          --speaker "$speaker" --split test | tail -n 1 > "$work/eval.json"
        python3 - "$work/eval.json" "$speaker" "$1" "$2" "$3" "$4" "$precision" "$iterations" "$seconds" "$form" <<'PY'
import json, sys
j = json.load(open(sys.argv[1]))
a = j["articulators"]
cc = sum(v["cc"] for v in a.values()) / len(a)
nmse = sum(v["nmse"] for v in a.values()) / len(a)
print(f"| {sys.argv[2]} | {sys.argv[3]} | {sys.argv[4]} | {sys.argv[5]} | {sys.argv[6]} | {sys.argv[10]} | {sys.argv[7]} | {sys.argv[8]} | {sys.argv[9]} | {cc:.6f} | {nmse:.6f} |")
PY
      done
    done
  done
} > "$dest/precision_cc.md.new"
mv "$dest/precision_cc.md.new" "$dest/precision_cc.md"
echo "wrote $dest/precision_cc.md"
