#!/usr/bin/env bash
# A mapper adapted to a voice it never heard, from that voice's audio alone (issue 26): STEM-E2VA's two
# speakers, trained on one (train split) and tested on the other (test split), in both directions.
# Each model (LMS-MLPG; MFCC, PCBF, LSF, LDA; N = 5, 8, 24; seeds 0-2) is scored unadapted and
# adapted by CMLLR (full; diagonal), MAP of the audio means (τ = 10), diagonal CMLLR + MAP, MLLR of the means,
# VTLN (the front end's warp on 0.80…1.20 by 0.02) alone and before diagonal CMLLR or MLLR, MLLR of means and
# variances (alone and after VTLN) and diagonal CMLLR with 2 and 4 regression classes (form "diagonal/K"), each estimated on the target's validation audio (its neutral takes, 45 s in all) cut to 5, 15
# and 30 s or whole, and on its test audio itself (unsupervised adaptation on the recordings
# being animated, 102 s). The target's motion is read only to score. Writes runs.csv (resumable:
# rows already there are kept) and tables.md. About 75 minutes on 2 cores (25 with SEEDS=0); METHODS="vtln:diagonal:0 …"
# runs those settings only (MLLR and the VTLN settings were run with SEEDS=0).
# Usage: results/adaptation/run.sh   (after scripts/build.sh native; AVMAP_DATA as results/common.sh)
source "$(cd "$(dirname "$0")" && pwd)/../common.sh"
here=$root/results/adaptation
dest=${AVMAP_OUT:-$here}   # AVMAP_OUT=DIR: write the results there instead of into the repository
models=$build/adaptation-models   # trained models, kept out of the repository (removed at the end)
mkdir -p "$models"
runs=$dest/runs.csv
[[ -s $runs ]] || echo "source,target,features,states,seed,method,form,prior,adapt_split,adapt_seconds,frames,cc_MH,cc_MW" > "$runs"
score() {  # model target method form[/classes] prior split seconds → frames,cc_MH,cc_MW
  local extra=() form=${4%/*} classes=1
  [[ $4 == */* ]] && classes=${4#*/}
  [[ $3 != none ]] && extra=(--adapt-split "$6" --adapt-method "$3" --adapt-form "$form" --adapt-classes "$classes" --adapt-prior "$5"
                             --adapt-seconds "$7" --adapt-iterations 50)
  "$avmap" eval --model "$1" --stem-e2va "$data/stem-e2va" --cache "$cache" --speaker "$2" --split test "${extra[@]}" --json | tail -n 1 |
    python3 -c 'import json, sys; j = json.load(sys.stdin); a = j["articulators"]
print("%d,%.6f,%.6f" % (j.get("adaptation", {}).get("frames", 0), a["MH"]["cc"], a["MW"]["cc"]))'
}
seeds=${SEEDS:-0 1 2}   # SEEDS=0: one seed (the table averages each configuration's seeds first)
settings=(none:-:0:-:0)
methods=${METHODS:-cmllr:full:0 cmllr:diagonal:0 map:full:10 cmllr+map:diagonal:10 mllr:full:0 vtln:diagonal:0 vtln+cmllr:diagonal:0
  vtln+mllr:full:0 mllr+var:full:0 vtln+mllr+var:full:0 cmllr:diagonal/2:0 cmllr:diagonal/4:0}
for method in $methods; do
  for amount in validation:5 validation:15 validation:30 validation:0 test:0; do settings+=("$method:$amount"); done
done
for pair in CXYF:DPM DPM:CXYF; do
  src=${pair%:*} tgt=${pair#*:}
  for features in mfcc pcbf lsf lda; do for n in 5 8 24; do for seed in $seeds; do
    model=$models/${src}_${features}_${n}_$seed.npz
    key="$src,$tgt,$features,$n,$seed"
    for setting in "${settings[@]}"; do
      IFS=: read -r method form prior split seconds <<< "$setting"
      row="$key,$method,$form,$prior,$split,$seconds"
      grep -q -F "$row," "$runs" && continue
      [[ -f $model ]] || "$avmap" -q train --stem-e2va "$data/stem-e2va" --cache "$cache" --speaker "$src" --method lms-mlpg \
        --features "$features" -N "$n" --seed "$seed" -o "$model" > /dev/null
      result=$(score "$model" "$tgt" "$method" "$form" "$prior" "$split" "$seconds")  # a failure ends the run (set -e)
      echo "$row,$result" >> "$runs"
    done
  done; done; done
done
rm -rf "$models"
python3 "$here/make_table.py" "$runs" > "$dest/tables.md"
echo "wrote $dest/tables.md"
