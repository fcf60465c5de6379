#!/usr/bin/env bash
# avmap stream on real STEM-E2VA audio: with a lag longer than the sentence
# its CSV is synth's, byte for byte, for the three methods; chunks of 1 to
# all samples, raw PCM and a WAV on standard input all give the same frames;
# a 100 ms lag stays close to offline synthesis; -o writes what standard
# output gets; the clear errors leave no file behind.
# Usage: test_stream.sh AVMAP_BINARY WORK_DIR DATA_DIR
set -u
avmap=$1
work=$2
data=$3
source "$(cd "$(dirname "$0")" && pwd)/lib.sh" || exit 1
enter_corpus_work "$data" "$work"
stem=$data/stem-e2va
wav=$stem/wavfiles/CXYFNE14.wav
train=CXYFIA01,CXYFIJ02,CXYFMA03,CXYFMJ04,CXYFIS05,CXYFMS06,CXYFIA07,CXYFIJ08
for m in lms hmmi rhmm; do
  "$avmap" -q train --stem-e2va "$stem" --utterance "$train" --features lda -N 6 --iterations 15 --method $m -o $m.npz ||
    { failed "training the $m model"; finish; exit 1; }
done

for m in lms hmmi rhmm; do
  "$avmap" -q synth --model $m.npz --audio "$wav" -o offline_$m.csv
  if "$avmap" -q stream --model $m.npz --input "$wav" --lag 1000000 > stream_$m.csv && cmp -s offline_$m.csv stream_$m.csv; then
    pass "$m: a lag longer than the sentence streams synth's CSV byte for byte"
  else
    failed "$m: stream with a full lag differs from synth"; diff offline_$m.csv stream_$m.csv | head -5
  fi
done

# The same frames whatever the chunks, and from standard input as raw PCM or as a WAV.
/usr/bin/python3 -c "import wave,sys; w=wave.open(sys.argv[1]); sys.stdout.buffer.write(w.readframes(w.getnframes()))" "$wav" > audio.raw
rate=$(/usr/bin/python3 -c "import wave,sys; print(wave.open(sys.argv[1]).getframerate())" "$wav")
"$avmap" -q stream --model hmmi.npz --input "$wav" --lag 6 --format jsonl --chunk 1000000 > whole.jsonl
same=1
for chunk in 1 7 4096; do
  "$avmap" -q stream --model hmmi.npz --input "$wav" --lag 6 --format jsonl --chunk $chunk > chunk_$chunk.jsonl
  cmp -s whole.jsonl chunk_$chunk.jsonl || { same=0; echo "chunk $chunk differs"; }
done
"$avmap" -q stream --model hmmi.npz --input - --rate "$rate" --lag 6 --format jsonl --chunk 333 < audio.raw > raw.jsonl
cmp -s whole.jsonl raw.jsonl || { same=0; echo "raw PCM on standard input differs"; }
cat "$wav" | "$avmap" -q stream --model hmmi.npz --input - --lag 6 --format jsonl > piped.jsonl
cmp -s whole.jsonl piped.jsonl || { same=0; echo "a WAV on standard input differs"; }
frames=$(wc -l < whole.jsonl)
if [ "$same" -eq 1 ] && [ "$frames" -eq "$(($(wc -l < offline_hmmi.csv) - 1))" ]; then
  pass "chunks of 1, 7, 4096 and all samples, raw PCM and a WAV on standard input give the same $frames frames"
else
  failed "chunking or standard input changes the stream"
fi

# A 100 ms lag: every frame, close to offline synthesis, and the run reported.
"$avmap" --json stream --model hmmi.npz --input "$wav" --lag 6 -o lag6.csv 2> report.json
if /usr/bin/python3 - lag6.csv offline_hmmi.csv report.json <<'PY'
import csv, json, sys
import numpy as np
a = [r for r in csv.DictReader(open(sys.argv[1]))]
b = [r for r in csv.DictReader(open(sys.argv[2]))]
r = json.loads(open(sys.argv[3]).read())
assert len(a) == len(b) == r["frames"], (len(a), len(b), r)
assert r["latency_ms"] > 100 and r["lag_frames"] == 6 and r["real_time_factor"] > 0, r
for name in ("MH", "MW"):
    x, y = np.array([float(q[name]) for q in a]), np.array([float(q[name]) for q in b])
    cc = np.corrcoef(x, y)[0, 1]
    print(f"{name}: lag 6 against offline CC {cc:.4f}")
    assert cc > 0.8, cc
PY
then pass "a 100 ms lag decides every frame close to offline synthesis, with latency and real-time factor reported"
else failed "lag 6"; cat report.json; fi

# -o gets what standard output gets.
"$avmap" -q stream --model lms.npz --input "$wav" --lag 6 > lag6_stdout.csv
"$avmap" -q stream --model lms.npz --input "$wav" --lag 6 -o lag6_file.csv
if cmp -s lag6_stdout.csv lag6_file.csv; then pass "-o writes what standard output gets"; else failed "-o differs from standard output"; fi

# Errors: one line, non-zero, nothing left behind.
head -c 1001 audio.raw > odd.raw
expect_error "a raw input that ends inside a sample" "inside a sample frame" out.csv \
  "$avmap" stream --model lms.npz --input - --rate "$rate" -o out.csv < odd.raw
head -c 400 audio.raw > short.raw
expect_error "a recording too short for the context" "too short" out.csv \
  "$avmap" stream --model lms.npz --input - --rate "$rate" -o out.csv < short.raw
expect_error "raw PCM without --rate" "for raw PCM give its rate" out.csv \
  "$avmap" stream --model lms.npz --input - -o out.csv < audio.raw
expect_error "--rate with a file" "has its own header" out.csv "$avmap" stream --model lms.npz --input "$wav" --rate 16000 -o out.csv
expect_error "an unknown output format" "csv or jsonl" out.csv "$avmap" stream --model lms.npz --input "$wav" --format xml -o out.csv
expect_error "a missing audio file" "no such file" out.csv "$avmap" stream --model lms.npz --input missing.wav -o out.csv
finish
