#!/usr/bin/env bash
# A mapper on a voice it never heard (issue 14 part 3, SPEC 1.6): STEM-E2VA's
# two speakers, trained on one and tested on the other in both directions,
# and pooled, without and with speaker normalisation, beside the same-speaker
# numbers. LMS-HMM and lms-mlpg, four feature sets (COMB left out: 90× the cost, and no better across speakers in a first look), N = 5…36, three seeds;
# every configuration picked on the validation split, reported on test.
# Speaker fields (avmap sweep, pipeline/sweep.hpp):
#   CXYF                         same speaker (Table I's setting)
#   CXYF:speaker                 same speaker, normalised (the model's own statistics of CXYF)
#   CXYF>DPM                     cross-speaker, nothing done
#   CXYF:speaker>DPM             normalised, nothing known of DPM (its audio's own, the training average visual frame)
#   CXYF:speaker>DPM@validation  normalised, DPM's statistics from a neutral recording (its validation split: NE takes)
#   CXYF+DPM>DPM, CXYF+DPM:speaker>DPM   pooled training, tested on each speaker
# Writes sweep.csv (resumable) and tables.md. About 15 minutes on 2 cores.
# Usage: results/crossspeaker/run.sh   (after scripts/build.sh native; AVMAP_DATA as results/common.sh)
source "$(cd "$(dirname "$0")" && pwd)/../common.sh"
here=$root/results/crossspeaker
dest=${AVMAP_OUT:-$here}   # AVMAP_OUT=DIR: write the results there instead of into the repository
mkdir -p "$dest"
fields=CXYF,DPM,CXYF:speaker,DPM:speaker
for pair in CXYF:DPM DPM:CXYF; do
  a=${pair%:*} b=${pair#*:}
  fields+=",$a>$b,$a:speaker>$b,$a:speaker>$b@validation,CXYF+DPM>$b,CXYF+DPM:speaker>$b"
done
"$avmap" -q sweep --stem-e2va "$data/stem-e2va" --cache "$cache" --speaker "$fields" --method lms,lms-mlpg \
  --features mfcc,pcbf,lsf,lda -N 5,8,12,16,24,36 --seed 0,1,2 -o "$dest/sweep.csv"
python3 "$here/make_table.py" "$dest/sweep.csv" > "$dest/tables.md"
echo "wrote $dest/tables.md"
