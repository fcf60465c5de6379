#!/usr/bin/env bash
# Every motion format end to end on the data folder's fixtures: a manifest
# written by `avmap corpus manifest`, `corpus scan`, then train → synth → eval
# → sweep of a tiny model (one or two utterances; training = evaluation
# split). MOCHA's CH and MVIEW's CH are scored like MH.
# Usage: test_formats.sh AVMAP_BINARY WORK_DIR DATA_DIR
set -u
avmap=$1
work=$2
data=$3
source "$(cd "$(dirname "$0")" && pwd)/lib.sh" || exit 1
enter_corpus_work "$data" "$work"
fixtures=$data/fixtures
stem=$data/stem-e2va

# STEM-E2VA: one utterance in the corpus layout.
mkdir -p stem/wavfiles stem/matfiles
ln -s "$stem/wavfiles/CXYFIA01.wav" stem/wavfiles/ && ln -s "$stem/matfiles/CXYFIA01.mat" stem/matfiles/
# Marker CSV: STEM-E2VA's lip channels at 60 Hz, as a motion-capture export would give them.
mkdir -p markers
ln -s "$stem/wavfiles/CXYFIJ01.wav" markers/take1.wav
"$avmap" -q features --stem-e2va "$stem" --utterance CXYFIJ01 --set visual -o markers/take1.csv > /dev/null

check_format() {  # name, expected articulators (comma-separated), manifest arguments..., then -- and extra loading flags
  local name=$1 articulators=$2; shift 2
  local manifest_args=() extra=()
  while [ $# -gt 0 ] && [ "$1" != "--" ]; do manifest_args+=("$1"); shift; done
  [ $# -gt 0 ] && shift
  extra=("$@")
  if ! "$avmap" corpus manifest "${manifest_args[@]}" -o "$name.json" > "$name.manifest.log" 2>&1; then
    failed "$name: corpus manifest"; cat "$name.manifest.log"; return
  fi
  if ! "$avmap" corpus scan --manifest "$name.json" "${extra[@]}" > "$name.scan.log" 2>&1; then
    failed "$name: corpus scan"; cat "$name.scan.log"; return
  fi
  if ! "$avmap" train --manifest "$name.json" "${extra[@]}" --features lpc -N 2 --method hmmi -o "$name.npz" > "$name.train.log" 2>&1; then
    failed "$name: train"; cat "$name.train.log"; return
  fi
  if ! "$avmap" synth --model "$name.npz" --manifest "$name.json" --split train "${extra[@]}" --out-dir "$name.synth" > "$name.synth.log" 2>&1 ||
     [ "$(wc -l < "$name.synth/summary.csv")" -lt 2 ]; then
    failed "$name: synth"; cat "$name.synth.log"; return
  fi
  if ! "$avmap" eval --model "$name.npz" --manifest "$name.json" --split train "${extra[@]}" --json > "$name.eval.json" 2> "$name.eval.log" ||
     ! /usr/bin/python3 - "$name.eval.json" "$articulators" <<'PY'
import json, math, sys
j = json.loads(open(sys.argv[1]).read().splitlines()[-1])
want = sys.argv[2].split(",")
assert list(j["articulators"]) == sorted(want) or set(j["articulators"]) == set(want), (j["articulators"], want)
for group in ("articulators", "visual", "components"):
    for name, s in j[group].items():
        assert math.isfinite(s["cc"]) and math.isfinite(s["nmse"]), (group, name, s)
for a in want:
    assert j["articulators"][a]["cc"] > 0.5, (a, j["articulators"][a])
PY
  then
    failed "$name: eval"; cat "$name.eval.json" "$name.eval.log"; return
  fi
  local header
  if ! "$avmap" sweep --manifest "$name.json" "${extra[@]}" --speaker all --features lpc --method rhmm,lms -N 2,3 --eval-split train \
       -o "$name.sweep.csv" > "$name.sweep.log" 2>&1 || [ "$(wc -l < "$name.sweep.csv")" -ne 5 ]; then
    failed "$name: sweep"; cat "$name.sweep.log"; return
  fi
  header=$(head -1 "$name.sweep.csv")
  for a in ${articulators//,/ }; do
    case "$header" in *",cc_${a}_train,"*) ;; *) failed "$name: sweep has no cc_${a}_train"; return ;; esac
  done
  pass "$name: manifest, scan, train, synth, eval ($articulators scored) and sweep"
}

check_format stem-e2va MH,MW --stem-e2va stem
check_format mocha MH,CH --folder "$fixtures/mocha-timit" --motion-format mocha -- --length-tolerance 0.3
check_format xrmb MH --folder "$fixtures/xrmb" --motion-format xrmb
check_format mview MH,CH --folder "$fixtures/haskins-mview" --motion-format mview --speaker-pattern '^([MF][0-9]+)_'
check_format csv MH,MW --folder markers --motion-format csv --motion-rate 60 \
  --channels UL_x,UL_y,UL_z,LL_x,LL_y,LL_z,LC_x,LC_y,LC_z,RC_x,RC_y,RC_z --articulator MH=UL_z-LL_z --articulator MW=LC_y-RC_y

# The MOCHA fixture's motion is 0.286 s shorter than its audio: without a wider tolerance it is skipped, and,
# being the only utterance, training has nothing left.
expect_error "mocha without --length-tolerance" "the utterance is not usable: fsew0_001: audio" out.npz \
  "$avmap" train --manifest mocha.json --features lpc -N 2 -o out.npz

finish
