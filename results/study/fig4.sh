#!/usr/bin/env bash
# Fig. 4: predicted (3-frame mean filter, as the paper) vs measured MH and MW
# for one validation and one test sentence per speaker, HMMI with LDA and the
# N that Table I's validation chose; the CCs are avmap eval's. → fig4.png, fig4/*.csv
source "$(dirname "$0")/common.sh"
out=$here/fig4
mkdir -p "$out"
for speaker in CXYF DPM; do
  n=$(report best-n --speaker "$speaker" --method hmmi --features lda)
  "$avmap" -q train "${corpus[@]}" --speaker "$speaker" --method hmmi --features lda -N "$n" --seed 0 -o "$build/fig4_$speaker.npz"
  for pair in validation:${speaker}NE03 test:${speaker}MJ14; do  # validation (text 03, neutral), test (text 14, moderate joy)
    split=${pair%%:*} id=${pair#*:}
    "$avmap" -q synth --model "$build/fig4_$speaker.npz" --audio "$data/stem-e2va/wavfiles/$id.wav" --mean-filter -o "$out/$id.predicted.csv"
    "$avmap" -q features --stem-e2va "$data/stem-e2va" --utterance "$id" --set articulators -o "$out/$id.measured.csv"
    "$avmap" -q eval --model "$build/fig4_$speaker.npz" "${corpus[@]}" --split "$split" --utterance "$id" --mean-filter \
      -o "$out/$id.eval.csv" > /dev/null
  done
done
report fig4
