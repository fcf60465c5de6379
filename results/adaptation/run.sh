#!/usr/bin/env bash
# A mapper adapted to a voice it never heard, from that voice's audio alone (issue 26): STEM-E2VA's two
# speakers, trained on one (train split) and tested on the other (test split), in both directions.
# Each model (LMS-MLPG; MFCC, PCBF, LSF, LDA; N = 5, 8, 24; seeds 0-2) is scored unadapted and
# after CMLLR (full and diagonal transforms) estimated on the target's validation audio (its
# neutral takes, 45 s in all) cut to 5, 15 and 30 s or whole, and on its test audio itself
# (unsupervised adaptation on the recordings being animated, 102 s). The target's motion is read
# only to score. Writes runs.csv (resumable: rows already there are kept) and tables.md.
# About 25 minutes on 2 cores.
# Usage: results/adaptation/run.sh   (after scripts/build.sh native; AVMAP_DATA as results/common.sh)
source "$(cd "$(dirname "$0")" && pwd)/../common.sh"
here=$root/results/adaptation
dest=${AVMAP_OUT:-$here}   # AVMAP_OUT=DIR: write the results there instead of into the repository
mkdir -p "$dest/models"
runs=$dest/runs.csv
[[ -s $runs ]] || echo "source,target,features,states,seed,form,adapt_split,adapt_seconds,frames,cc_MH,cc_MW" > "$runs"
score() {  # model target form split seconds → one CSV row's scores
  local extra=()
  [[ $3 != none ]] && extra=(--adapt-split "$4" --adapt-form "$3" --adapt-seconds "$5" --adapt-iterations 50)
  "$avmap" eval --model "$1" --stem-e2va "$data/stem-e2va" --cache "$cache" --speaker "$2" --split test "${extra[@]}" --json |
    tail -n 1 | python3 -c 'import json, sys; j = json.load(sys.stdin); a = j["articulators"]
print(f"{j.get(\"adaptation\", {}).get(\"frames\", 0)},{a[\"MH\"][\"cc\"]:.6f},{a[\"MW\"][\"cc\"]:.6f}")'
}
for pair in CXYF:DPM DPM:CXYF; do
  src=${pair%:*} tgt=${pair#*:}
  for features in mfcc pcbf lsf lda; do for n in 5 8 24; do for seed in 0 1 2; do
    model=$dest/models/${src}_${features}_${n}_$seed.npz
    key="$src,$tgt,$features,$n,$seed"
    if ! grep -q "^$key," "$runs"; then
      "$avmap" -q train --stem-e2va "$data/stem-e2va" --cache "$cache" --speaker "$src" --method lms-mlpg --features "$features" \
        -N "$n" --seed "$seed" -o "$model" > /dev/null
    fi
    for setting in none:-:0 full:validation:5 full:validation:15 full:validation:30 full:validation:0 full:test:0 \
                   diagonal:validation:5 diagonal:validation:15 diagonal:validation:30 diagonal:validation:0 diagonal:test:0; do
      IFS=: read -r form split seconds <<< "$setting"
      row="$key,$form,$split,$seconds"
      grep -q "^$row," "$runs" && continue
      echo "$row,$(score "$model" "$tgt" "$form" "$split" "$seconds")" >> "$runs"
    done
  done; done; done
done
rm -rf "$dest/models"
python3 "$here/make_table.py" "$runs" > "$dest/tables.md"
echo "wrote $dest/tables.md"
