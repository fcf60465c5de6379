#!/usr/bin/env bash
# Regenerates results/stream/README.md's tables: what a short lag costs
# avmap stream on the STEM-E2VA test split (CC and NMSE of MH and MW,
# offline synthesis against streams with lags 0, 6 = 100 ms and 30 frames,
# and lag 6 with no pitch look-ahead), for the three methods on LDA with
# N = 24 (Table II's size) for each speaker; then bench_stream (real-time
# factor and latency per lag, median of 5).
# Usage: results/stream/run.sh   (after scripts/build.sh native; AVMAP_DATA as results/common.sh)
source "$(cd "$(dirname "$0")" && pwd)/../common.sh"
here=$root/results/stream
dest=${AVMAP_OUT:-$here}   # AVMAP_OUT=DIR: write the results there instead of into the repository
mkdir -p "$dest"
work=$build/stream-results
mkdir -p "$work"
rows=$work/cc.jsonl
: > "$rows"
for speaker in CXYF DPM; do
  for method in rhmm lms hmmi; do
    model=$work/${speaker}_${method}.npz
    "$avmap" -q train --stem-e2va "$data/stem-e2va" --cache "$cache" --speaker $speaker --split train --features lda -N 24 \
      --method $method -o "$model" > /dev/null
    for run in "offline" "0 0" "6 6" "6 0" "30 30"; do
      if [[ $run == offline ]]; then extra=(); else read -r lag pitch <<< "$run"; extra=(--stream-lag "$lag" --pitch-lookahead "$pitch"); fi
      "$avmap" --json eval --model "$model" --stem-e2va "$data/stem-e2va" --cache "$cache" --speaker $speaker --split test "${extra[@]}" |
        tail -1 | python3 -c "import json,sys; j=json.load(sys.stdin); j['speaker']='$speaker'; j['method']='$method'; print(json.dumps(j))" >> "$rows"
    done
  done
done
"$build/bench/bench_stream" --benchmark_format=json --benchmark_repetitions=5 --benchmark_report_aggregates_only=true \
  --benchmark_filter='D:10/N:24/M:1|D:36/N:24/M:4|D:10/N:48/M:8|front_end' > "$dest/bench.json"
python3 "$here/make_tables.py" "$rows" "$dest/bench.json" > "$dest/tables.md"
cp "$rows" "$dest/cc.jsonl"
echo "wrote $dest/tables.md"
