#!/usr/bin/env bash
# CLI round trip on real STEM-E2VA utterances: train → synth → eval → sweep,
# a new speaker's folder with a flawed utterance (the corpus policy), corpus
# scan and manifest, global flags after the subcommand, and the bad inputs.
# Usage: test_av.sh AVMAP_BINARY WORK_DIR DATA_DIR
set -u
avmap=$1
work=$2
data=$3
source "$(cd "$(dirname "$0")" && pwd)/lib.sh" || exit 1
enter_corpus_work "$data" "$work"
stem=$data/stem-e2va

# A new speaker "NEWS" in the STEM-E2VA layout: CXYF's files under new names,
# and one training take whose audio is 112 ms longer than its motion.
mkdir -p news/wavfiles news/matfiles
for take in IA01 IA02 IJ01 IJ02 MA01 NE01 IA13 IJ14; do
  ln -s "$stem/wavfiles/CXYF$take.wav" "news/wavfiles/NEWS$take.wav"
  ln -s "$stem/matfiles/CXYF$take.mat" "news/matfiles/NEWS$take.mat"
done
ln -s "$stem/matfiles/CXYFMA02.mat" news/matfiles/NEWSMA02.mat
/usr/bin/python3 - "$stem/wavfiles/CXYFMA02.wav" news/wavfiles/NEWSMA02.wav <<'PY'
import sys, wave
with wave.open(sys.argv[1]) as w:
    params, frames = w.getparams(), w.readframes(w.getnframes())
extra = int(0.112 * params.framerate) * params.sampwidth * params.nchannels
with wave.open(sys.argv[2], "wb") as out:
    out.setparams(params)
    out.writeframes(frames + frames[-extra:])
PY

# corpus scan: every problem at once, a non-zero exit when an utterance is unusable.
if "$avmap" corpus scan --stem-e2va news > scan.log 2> scan.err; then
  failed "corpus scan of a flawed folder: exit status 0"
elif grep -q "^NEWSMA02  *train  *error  *audio" scan.log && grep -q "difference 0.112 s, tolerance 0.050 s" scan.log &&
     grep -q "corpus scan: 8 usable (test 2, train 5, validation 1), 1 unusable" scan.log && [ "$(wc -l < scan.err)" -eq 1 ] &&
     grep -q "1 of 9 utterances unusable" scan.err; then
  pass "corpus scan names the flawed utterance and why, and exits non-zero"
else
  failed "corpus scan"; cat scan.log scan.err
fi
if "$avmap" corpus scan --stem-e2va news --length-tolerance 0.2 --json > scan.json 2> scan.err &&
   /usr/bin/python3 -c "import json; j = json.load(open('scan.json')); assert j['unusable'] == 0 and j['usable'] == 9, j"; then
  pass "corpus scan --json with a wider tolerance: all usable"
else
  failed "corpus scan --json"; cat scan.json scan.err
fi

# The README's commands alone: the flaw is reported, the utterance skipped, the rest used.
if "$avmap" train --stem-e2va news --speaker NEWS --features lpc -N 4 --method hmmi -o news.npz > train.log 2> train.err &&
   [ -s news.npz ] && [ "$(wc -l < train.err)" -eq 1 ] &&
   grep -q "warning: train: skipping NEWSMA02: audio .*NEWSMA02.wav lasts .* (difference 0.112 s" train.err &&
   grep -q "on 5 utterances (1 skipped)" train.log &&
   /usr/bin/python3 - news.npz <<'PY'
import json, sys, numpy as np
meta = json.loads(np.load(sys.argv[1])["meta"].item())
assert meta["trained_on"] == ["NEWSIA01", "NEWSIA02", "NEWSIJ01", "NEWSIJ02", "NEWSMA01"], meta["trained_on"]
assert [s["id"] for s in meta["skipped"]] == ["NEWSMA02"] and "0.112 s" in meta["skipped"][0]["reason"], meta["skipped"]
assert meta["front_end"]["hamming"] is True and meta["front_end"]["mfcc"]["fft_length"] == 0, meta["front_end"]
PY
then
  pass "train on a new speaker: the flawed utterance is skipped with one warning and recorded in the bundle"
else
  failed "train on a new speaker"; cat train.log train.err
fi
# train --bounded-densities: every JSON iteration record carries the pairs computed and its likelihood bound.
if "$avmap" --json train --stem-e2va news --features lpc -N 4 --iterations 6 --bounded-densities -o bounded.npz > bounded.json 2> bounded.err &&
   [ -s bounded.npz ] && /usr/bin/python3 - bounded.json <<'PY'
import json, sys
rows = [r for r in map(json.loads, open(sys.argv[1])) if "exact_fraction" in r]
assert rows and rows[0]["exact_fraction"] == 1.0, rows
assert all(r["log_likelihood_bound"] >= r["log_likelihood"] and 0 < r["exact_fraction"] <= 1 for r in rows), rows
PY
then
  pass "train --bounded-densities: pairs computed and a likelihood bound per iteration"
else
  failed "train --bounded-densities"; cat bounded.json bounded.err
fi
expect_error "--strict makes the flaw an error" "1 of 6 utterances unusable (strict corpus policy): NEWSMA02: audio" strict.npz \
  "$avmap" train --stem-e2va news --features lpc -N 4 --strict -o strict.npz
if "$avmap" train --stem-e2va news --features lpc -N 4 --length-tolerance 0.2 -o wide.npz > wide.log 2>&1 && grep -q "on 6 utterances (0 skipped)" wide.log; then
  pass "--length-tolerance 0.2 admits the flawed utterance"
else
  failed "--length-tolerance"; cat wide.log
fi

# synth over a split, one CSV per utterance plus a summary; --json reports HMMI's EM per sentence.
if "$avmap" synth --model news.npz --stem-e2va news --split test --out-dir synth --json > synth.json 2> synth.err &&
   [ -s synth/NEWSIA13.csv ] && [ -s synth/NEWSIJ14.csv ] && [ "$(wc -l < synth/summary.csv)" -eq 3 ] &&
   head -1 synth/NEWSIA13.csv | grep -q "^frame,time,pc_1,pc_2,pc_3,pc_4,UL_x,.*,MH,MW$" &&
   /usr/bin/python3 - <<'PY'
import json
lines = [json.loads(l) for l in open("synth.json")]
per_sentence = [l for l in lines if "utterance" in l]
assert [l["utterance"] for l in per_sentence] == ["NEWSIA13", "NEWSIJ14"], lines
for l in per_sentence:
    h = l["hmmi"]
    assert h["iterations"] >= 1 and len(h["log_likelihoods"]) == h["iterations"] + 1, h
    assert all(b >= a - 1e-9 * abs(a) for a, b in zip(h["log_likelihoods"], h["log_likelihoods"][1:])), h
assert lines[-1]["synthesised"] == 2, lines[-1]
PY
then
  pass "synth --split test --out-dir: one CSV per utterance, summary.csv, HMMI iterations and log-likelihoods in --json"
else
  failed "synth over a split"; cat synth.json synth.err
fi
if "$avmap" synth --model news.npz --audio "$stem/wavfiles/CXYFIA13.wav" "$stem/wavfiles/CXYFIJ14.wav" --out-dir files > files.log 2>&1 &&
   cmp -s files/CXYFIA13.csv synth/NEWSIA13.csv && [ "$(wc -l < files/summary.csv)" -eq 3 ]; then
  pass "synth over several audio files equals synth over the split"
else
  failed "synth over files"; cat files.log
fi
if "$avmap" synth --model news.npz --audio "$stem/wavfiles/CXYFIA13.wav" -o one.csv > one.log 2>&1 && cmp -s one.csv synth/NEWSIA13.csv; then
  pass "synth of one file with -o"
else
  failed "synth of one file"; cat one.log
fi

# eval: per articulator, visual channel and PCA component; global flags after the subcommand.
if "$avmap" eval --model news.npz --stem-e2va news --split train --json > eval.json 2> eval.log &&
   /usr/bin/python3 - <<'PY'
import json
j = json.loads(open("eval.json").read().splitlines()[-1])
assert set(j["articulators"]) == {"MH", "MW"} and len(j["visual"]) == 12 and set(j["components"]) == {"pc_1", "pc_2", "pc_3", "pc_4"}, j
assert j["articulators"]["MH"]["cc"] > 0.5, j["articulators"]
assert j["utterances"] == 5 and j["skipped"][0]["id"] == "NEWSMA02", j
PY
then
  pass "eval ... --json (flag after the subcommand): articulators, visual channels and PCA components; CC(MH) on train > 0.5"
else
  failed "eval --json"; cat eval.json eval.log
fi
if "$avmap" eval --model news.npz --stem-e2va news -q -o scores.csv > eval.log 2>&1 &&
   head -1 scores.csv | grep -q "^utterance,cc_MH,nmse_MH,cc_MW,nmse_MW,cc_UL_x,nmse_UL_x,.*,cc_pc_4,nmse_pc_4$" &&
   [ "$(wc -l < scores.csv)" -eq 5 ] && grep -q "^sentence_mean," scores.csv; then
  pass "eval -o: a CSV row per utterance, pooled and sentence mean"
else
  failed "eval CSV"; cat eval.log; head -2 scores.csv
fi

# corpus manifest: the folder as a manifest; every command takes it.
if "$avmap" corpus manifest --stem-e2va news -o news.json > manifest.log 2>&1 &&
   grep -q '"motion_format": "stem-e2va"' news.json && grep -q '"audio": "news/wavfiles/NEWSIA01.wav"' news.json &&
   "$avmap" -q eval --model news.npz --manifest news.json -o scores2.csv > /dev/null 2>&1 && cmp -s scores.csv scores2.csv; then
  pass "corpus manifest --stem-e2va writes a manifest (paths relative to it) that evaluates the same"
else
  failed "corpus manifest"; cat manifest.log; head -20 news.json
fi

# adapt: a new voice from its audio alone. The voice: DPM's neutral takes, whose motion files are
# replaced by garbage (adaptation must never read them).
mkdir -p voice/wavfiles voice/matfiles
for take in NE01 NE02 NE03 NE04; do
  ln -s "$stem/wavfiles/DPM$take.wav" "voice/wavfiles/DPM$take.wav"
  echo "not a MATLAB file" > "voice/matfiles/DPM$take.mat"
done
if "$avmap" adapt --model news.npz --stem-e2va voice --split validation --adapt-seconds 6 -o voice.npz --json > adapt.json 2> adapt.err &&
   /usr/bin/python3 - adapt.json <<'PY'
import json, sys
j = json.loads(open(sys.argv[1]).read().splitlines()[-1])
ll = j["log_likelihood_per_frame"]
assert j["frames"] == 360 and j["decreases"] == 0 and ll["after"] > ll["before"], j
assert j["form"] == "diagonal" and j["source"].startswith("DPM validation split"), j
PY
then
  pass "adapt on a corpus split's audio (its motion files are garbage and never read): 6 s, likelihood up, no decreases"
else
  failed "adapt on a corpus split"; cat adapt.json adapt.err
fi
# The same adaptation from the audio files, and from eval --adapt-split: the same transform, the same scores.
wavs=$(ls voice/wavfiles/DPMNE0[1-4].wav | paste -sd, -)
if "$avmap" -q adapt --model news.npz --audio "$wavs" --adapt-seconds 6 -o voice_files.npz > /dev/null 2>&1 &&
   "$avmap" -q eval --model voice.npz --stem-e2va "$stem" --speaker DPM --split test --utterance DPMIA13 -o adapted.csv > /dev/null 2>&1 &&
   "$avmap" -q eval --model voice_files.npz --stem-e2va "$stem" --speaker DPM --split test --utterance DPMIA13 -o adapted_files.csv > /dev/null 2>&1 &&
   "$avmap" -q eval --model news.npz --stem-e2va "$stem" --speaker DPM --split test --utterance DPMIA13 \
     --adapt-split validation --adapt-seconds 6 -o adapted_split.csv > /dev/null 2>&1 &&
   "$avmap" -q eval --model news.npz --stem-e2va "$stem" --speaker DPM --split test --utterance DPMIA13 -o plain.csv > /dev/null 2>&1 &&
   cmp -s adapted.csv adapted_files.csv && cmp -s adapted.csv adapted_split.csv && ! cmp -s adapted.csv plain.csv; then
  pass "adapt --audio, adapt on a split and eval --adapt-split give the same adapted scores (and not the unadapted ones)"
else
  failed "adapt: files, split and eval --adapt-split disagree"; head -3 adapted.csv adapted_files.csv adapted_split.csv plain.csv
fi
if "$avmap" synth --model voice.npz --audio "$stem/wavfiles/DPMIA13.wav" -o voice.csv > /dev/null 2>&1 &&
   "$avmap" synth --model news.npz --audio "$stem/wavfiles/DPMIA13.wav" -o plain_synth.csv > /dev/null 2>&1 && ! cmp -s voice.csv plain_synth.csv &&
   "$avmap" stream --model voice.npz --input "$stem/wavfiles/DPMIA13.wav" --lag 100000 -o voice_stream.csv > /dev/null 2>&1 &&
   cmp -s voice.csv voice_stream.csv; then
  pass "synth and stream use an adapted bundle's transform (stream = synth at a full lag)"
else
  failed "synth/stream with an adapted bundle"
fi
# MAP of the audio means after a diagonal transform: the bundle, eval --adapt-split and stream agree.
if "$avmap" -q adapt --model news.npz --stem-e2va voice --split validation --adapt-method cmllr+map --adapt-form diagonal \
     --adapt-prior 5 --adapt-seconds 6 -o voice_map.npz > /dev/null 2>&1 &&
   "$avmap" -q eval --model voice_map.npz --stem-e2va "$stem" --speaker DPM --split test --utterance DPMIA13 -o map.csv > /dev/null 2>&1 &&
   "$avmap" -q eval --model news.npz --stem-e2va "$stem" --speaker DPM --split test --utterance DPMIA13 --adapt-split validation \
     --adapt-method cmllr+map --adapt-form diagonal --adapt-prior 5 --adapt-seconds 6 -o map_split.csv > /dev/null 2>&1 &&
   cmp -s map.csv map_split.csv && ! cmp -s map.csv adapted.csv &&
   "$avmap" synth --model voice_map.npz --audio "$stem/wavfiles/DPMIA13.wav" -o map_synth.csv > /dev/null 2>&1 &&
   "$avmap" stream --model voice_map.npz --input "$stem/wavfiles/DPMIA13.wav" --lag 100000 -o map_stream.csv > /dev/null 2>&1 &&
   cmp -s map_synth.csv map_stream.csv; then
  pass "adapt --adapt-method cmllr+map: the bundle, eval --adapt-split and stream agree"
else
  failed "adapt cmllr+map"
fi
# MLLR of the audio means: the bundle (which records the transform) and eval --adapt-split agree, and differ from unadapted.
if "$avmap" --json adapt --model news.npz --stem-e2va voice --split validation --adapt-method mllr --adapt-seconds 6 \
     -o voice_mllr.npz > mllr.json 2>&1 && grep -q '"method":"mllr"' mllr.json &&
   "$avmap" -q eval --model voice_mllr.npz --stem-e2va "$stem" --speaker DPM --split test --utterance DPMIA13 -o mllr.csv > /dev/null 2>&1 &&
   "$avmap" -q eval --model news.npz --stem-e2va "$stem" --speaker DPM --split test --utterance DPMIA13 --adapt-split validation \
     --adapt-method mllr --adapt-seconds 6 -o mllr_split.csv > /dev/null 2>&1 &&
   cmp -s mllr.csv mllr_split.csv && ! cmp -s mllr.csv plain.csv; then
  pass "adapt --adapt-method mllr: the bundle and eval --adapt-split agree, and differ from the unadapted model"
else
  failed "adapt mllr"; cat mllr.json
fi
# MLLR of the means, then of the variances: the bundle (with both transforms) and eval --adapt-split agree.
if "$avmap" --json adapt --model news.npz --stem-e2va voice --split validation --adapt-method mllr+var --adapt-seconds 6 \
     -o voice_mllr_var.npz > mllr_var.json 2>&1 && grep -q '"method":"mllr+var"' mllr_var.json &&
   "$avmap" -q eval --model voice_mllr_var.npz --stem-e2va "$stem" --speaker DPM --split test --utterance DPMIA13 -o mllr_var.csv > /dev/null 2>&1 &&
   "$avmap" -q eval --model news.npz --stem-e2va "$stem" --speaker DPM --split test --utterance DPMIA13 --adapt-split validation \
     --adapt-method mllr+var --adapt-seconds 6 -o mllr_var_split.csv > /dev/null 2>&1 &&
   cmp -s mllr_var.csv mllr_var_split.csv && ! cmp -s mllr_var.csv mllr.csv; then
  pass "adapt --adapt-method mllr+var: the bundle and eval --adapt-split agree, and differ from MLLR of the means alone"
else
  failed "adapt mllr+var"; cat mllr_var.json
fi
# CMLLR with regression classes: a transform per class of the audio components, applied in model space; the
# bundle, eval --adapt-split, synth and stream agree.
if "$avmap" --json adapt --model news.npz --stem-e2va voice --split validation --adapt-classes 2 --adapt-seconds 6 \
     -o voice_classes.npz > classes.json 2>&1 && grep -q '"classes":2' classes.json &&
   "$avmap" -q eval --model voice_classes.npz --stem-e2va "$stem" --speaker DPM --split test --utterance DPMIA13 -o classes.csv > /dev/null 2>&1 &&
   "$avmap" -q eval --model news.npz --stem-e2va "$stem" --speaker DPM --split test --utterance DPMIA13 --adapt-split validation \
     --adapt-classes 2 --adapt-seconds 6 -o classes_split.csv > /dev/null 2>&1 &&
   cmp -s classes.csv classes_split.csv && ! cmp -s classes.csv adapted.csv &&
   "$avmap" synth --model voice_classes.npz --audio "$stem/wavfiles/DPMIA13.wav" -o classes_synth.csv > /dev/null 2>&1 &&
   "$avmap" stream --model voice_classes.npz --input "$stem/wavfiles/DPMIA13.wav" --lag 100000 -o classes_stream.csv > /dev/null 2>&1 &&
   cmp -s classes_synth.csv classes_stream.csv; then
  pass "adapt --adapt-classes 2: the bundle, eval --adapt-split, synth and stream agree, and differ from one transform"
else
  failed "adapt --adapt-classes"; cat classes.json
fi
expect_error "adapt: classes for MAP" "regression classes are CMLLR's" x.npz \
  "$avmap" adapt --model news.npz --audio "$stem/wavfiles/DPMNE01.wav" --adapt-method map --adapt-classes 2 -o x.npz
# VTLN, then CMLLR: the warp is chosen on the grid and recorded; the adapted bundle's front end reads at it in
# eval (= eval --adapt-split, which reads the evaluated audio again at the warp), synth and stream. On an MFCC
# model (news.npz's LPC is not warped): DPM's male voice under CXYF's model, a warp below 1.
if "$avmap" -q train --stem-e2va news --speaker NEWS --features mfcc -N 4 --method lms -o news_mfcc.npz > /dev/null 2>&1 &&
   "$avmap" --json adapt --model news_mfcc.npz --stem-e2va voice --split validation --adapt-method vtln+cmllr --adapt-seconds 6 \
     -o voice_vtln.npz > vtln.json 2> vtln.err &&
   /usr/bin/python3 - vtln.json <<'PY' &&
import json, sys
j = json.loads(open(sys.argv[1]).read().splitlines()[-1])
grid = j["warp_grid"]
assert j["method"] == "vtln+cmllr" and len(grid) == 21 and grid[10]["warp"] == 1.0, j
best = max(grid, key=lambda g: g["log_likelihood_per_frame"])
assert j["warp"] == best["warp"] and j["log_likelihood_per_frame"]["before"] == grid[10]["log_likelihood_per_frame"], j
assert j["warp"] < 1.0, j
print("vtln warp", j["warp"])
PY
   "$avmap" -q eval --model voice_vtln.npz --stem-e2va "$stem" --speaker DPM --split test --utterance DPMIA13 -o vtln.csv > /dev/null 2>&1 &&
   "$avmap" -q eval --model news_mfcc.npz --stem-e2va "$stem" --speaker DPM --split test --utterance DPMIA13 --adapt-split validation \
     --adapt-method vtln+cmllr --adapt-seconds 6 -o vtln_split.csv > /dev/null 2>&1 &&
   cmp -s vtln.csv vtln_split.csv &&
   "$avmap" synth --model voice_vtln.npz --audio "$stem/wavfiles/DPMIA13.wav" -o vtln_synth.csv > /dev/null 2>&1 &&
   "$avmap" stream --model voice_vtln.npz --input "$stem/wavfiles/DPMIA13.wav" --lag 100000 -o vtln_stream.csv > /dev/null 2>&1 &&
   cmp -s vtln_synth.csv vtln_stream.csv; then
  pass "adapt --adapt-method vtln+cmllr: the warp of the grid's best likelihood; the bundle, eval --adapt-split, synth and stream agree"
else
  failed "adapt vtln+cmllr"; cat vtln.json vtln.err
fi
# A stream adapting to its own first 2 s (of 3.5): the same as adapt --audio on a recording of those 2 s, then synth of the whole.
/usr/bin/python3 - "$stem/wavfiles/DPMIA13.wav" first2.wav <<'PY'
import sys, wave
with wave.open(sys.argv[1]) as w:
    params, frames = w.getparams(), w.readframes(int(2 * w.getframerate()))
with wave.open(sys.argv[2], "wb") as out:
    out.setparams(params)
    out.writeframes(frames)
PY
if "$avmap" -q adapt --model news.npz --audio first2.wav -o self.npz > /dev/null 2>&1 &&
   "$avmap" -q synth --model self.npz --audio "$stem/wavfiles/DPMIA13.wav" -o self_synth.csv > /dev/null 2>&1 &&
   "$avmap" --json stream --model news.npz --input "$stem/wavfiles/DPMIA13.wav" --adapt-seconds 2 --lag 100000 -o self_stream.csv 2> self.json &&
   cmp -s self_synth.csv self_stream.csv && ! cmp -s self_stream.csv plain_synth.csv && grep -q '"adaptation"' self.json; then
  pass "stream --adapt-seconds 2 adapts to its own first 2 s: = adapt on those 2 s, then synth"
else
  failed "stream --adapt-seconds"; cat self.json
fi
if "$avmap" -q adapt --model news_mfcc.npz --audio first2.wav --adapt-method vtln -o self_vtln.npz > /dev/null 2>&1 &&
   "$avmap" -q synth --model self_vtln.npz --audio "$stem/wavfiles/DPMIA13.wav" -o self_vtln_synth.csv > /dev/null 2>&1 &&
   "$avmap" -q stream --model news_mfcc.npz --input "$stem/wavfiles/DPMIA13.wav" --adapt-seconds 2 --adapt-method vtln --lag 100000 \
     -o self_vtln_stream.csv > /dev/null 2>&1 &&
   cmp -s self_vtln_synth.csv self_vtln_stream.csv; then
  pass "stream --adapt-seconds 2 --adapt-method vtln: = adapt vtln on those 2 s, then synth"
else
  failed "stream --adapt-seconds with vtln"
fi
expect_error "stream --adapt-seconds: too little audio" "adapting to its first" x.csv \
  "$avmap" stream --model news.npz --input "$stem/wavfiles/DPMIA13.wav" --adapt-seconds 0.01 -o x.csv
expect_error "adapt: an unknown form" "unknown transform form 'affine' (forms: full, block, diagonal, bias)" x.npz \
  "$avmap" adapt --model news.npz --audio "$stem/wavfiles/DPMNE01.wav" --adapt-form affine -o x.npz
expect_error "adapt: an unknown method" "unknown adaptation method 'sat' (methods: cmllr, map, cmllr+map, mllr, mllr+var, each with or without vtln+" x.npz \
  "$avmap" adapt --model news.npz --audio "$stem/wavfiles/DPMNE01.wav" --adapt-method sat -o x.npz
expect_error "adapt: a bad VTLN grid" "the warp range .1.2, 0.8. is empty" x.npz \
  "$avmap" adapt --model news.npz --audio "$stem/wavfiles/DPMNE01.wav" --adapt-method vtln --adapt-warps 1.2,0.8,0.02 -o x.npz
expect_error "adapt: audio and a corpus" "give --audio FILE… or a corpus" x.npz \
  "$avmap" adapt --model news.npz --audio "$stem/wavfiles/DPMNE01.wav" --stem-e2va voice -o x.npz
expect_error "eval --adapt-split: two speakers" "--adapt-split adapts to one speaker; the selection holds 2 (CXYF, DPM)" x.csv \
  "$avmap" eval --model news.npz --stem-e2va "$stem" --speaker CXYF,DPM --utterance CXYFIA13,DPMIA13 --adapt-split validation -o x.csv

# Speaker-adaptive training over two pooled speakers: a CMLLR transform per training speaker, then Baum-Welch
# again on the transformed audio; the bundle and the JSON say how the last round went.
if "$avmap" --json train --stem-e2va "$stem" --speaker CXYF+DPM --utterance CXYFIA01,CXYFIA02,CXYFMA03,DPMIA01,DPMIA02,DPMMA03 \
     --features mfcc -N 3 --iterations 5 --method lms --sat 2 -o sat.npz > sat.json 2> sat.err &&
   /usr/bin/python3 - sat.json sat.npz <<'PY'
import json, sys, zipfile, numpy as np, io
j = json.loads(open(sys.argv[1]).read().splitlines()[-1])
s = j["sat"]
assert s["rounds"] == 2 and s["form"] == "diagonal" and [p["speaker"] for p in s["speakers"]] == ["CXYF", "DPM"], s
for p in s["speakers"]:
    ll = p["log_likelihood_per_frame"]
    assert ll["after"] >= ll["before"], p
meta = json.loads(np.load(io.BytesIO(zipfile.ZipFile(sys.argv[2]).read("meta.npy"))).tobytes())
assert meta["sat"]["rounds"] == 2 and len(meta["sat"]["speakers"]) == 2, meta["sat"]
PY
then
  pass "train --sat 2: speaker-adaptive training over CXYF+DPM, recorded in the bundle"
else
  failed "train --sat"; cat sat.json sat.err
fi
# Pooled training with the training speakers warped: DPM warped to CXYF's voice (the first speaker), below 1 for
# a male voice under a female one; the bundle's front end stays unwarped and records the warps.
if "$avmap" --json train --stem-e2va "$stem" --speaker CXYF+DPM --utterance CXYFIA01,CXYFIA02,CXYFMA03,DPMIA01,DPMIA02,DPMMA03 \
     --features mfcc -N 3 --iterations 5 --method lms --vtln -o vtln_train.npz > vtln_train.json 2> vtln_train.err &&
   /usr/bin/python3 - vtln_train.json vtln_train.npz <<'PY'
import json, sys, zipfile, numpy as np, io
j = json.loads(open(sys.argv[1]).read().splitlines()[-1])
w = j["training_warps"]
assert [x["speaker"] for x in w] == ["CXYF", "DPM"] and w[0]["warp"] == 1.0 and w[1]["warp"] < 1.0, w
meta = json.loads(np.load(io.BytesIO(zipfile.ZipFile(sys.argv[2]).read("meta.npy"))).tobytes())
assert "warp" not in meta["front_end"] and meta["training_warps"][1]["warp"] == w[1]["warp"], meta
print("DPM warped to CXYF by", w[1]["warp"])
PY
then
  pass "train --vtln: DPM's warp to CXYF's voice is below 1, recorded in the bundle, whose front end stays unwarped"
else
  failed "train --vtln"; cat vtln_train.json vtln_train.err
fi
expect_error "train --vtln: one speaker" "warping the training speakers pools several; the selection has 1 (NEWS)" out.npz \
  "$avmap" train --stem-e2va news --utterance NEWSIA01,NEWSIA02 --vtln -N 2 --features lpc -o out.npz
expect_error "train --sat: one speaker" "speaker-adaptive training pools several speakers; the training set has 1 (NEWS)" out.npz \
  "$avmap" train --stem-e2va news --utterance NEWSIA01,NEWSIA02 --sat 1 -N 2 --features lpc -o out.npz
expect_error "N < 1" "--states must be at least 1" out.npz "$avmap" train --stem-e2va news --states 0 -o out.npz
expect_error "unknown feature" "unknown feature set 'plp' (expected one of pp, lpc, lsf, mfcc, pcbf, comb, lda)" out.npz \
  "$avmap" train --stem-e2va news --features plp -o out.npz
expect_error "unknown split lists the valid ones" "no split 'valid' in STEM-E2VA (splits: train, test, validation)" out.npz \
  "$avmap" train --stem-e2va news --split valid -o out.npz
expect_error "unknown speaker lists the valid ones" "no speaker 'CXYF' in STEM-E2VA (speakers: NEWS; A+B pools speakers, all selects every one)" out.npz \
  "$avmap" train --stem-e2va news --speaker CXYF -o out.npz
expect_error "missing manifest" "absent.json: no such file" out.npz "$avmap" train --manifest absent.json -o out.npz
expect_error "missing audio" "absent.wav: no such file" out.csv "$avmap" synth --model news.npz --audio absent.wav -o out.csv
expect_error "several files need --out-dir" "give --out-dir DIR" out.csv "$avmap" synth --model news.npz --audio a.wav b.wav -o out.csv
/usr/bin/python3 - <<'PY'
import struct, wave
with wave.open("short.wav", "wb") as w:
    w.setnchannels(1); w.setsampwidth(2); w.setframerate(16000)
    w.writeframes(struct.pack("<160h", *([1000, -1000] * 80)))
PY
expect_error "too short for the context" "short.wav: too short: 1 frames, the ±5-frame context needs at least 11" out.csv \
  "$avmap" synth --model news.npz --audio short.wav -o out.csv
/usr/bin/python3 - <<'PY'
import json, zipfile
with zipfile.ZipFile("news.npz") as z, zipfile.ZipFile("future.npz", "w") as out:
    for item in z.infolist():
        data = z.read(item.filename)
        if item.filename == "meta.npy":
            header_end = data.index(b"\n") + 1
            meta = json.loads(data[header_end:].rstrip(b"\0 ").decode())
            meta["version"] = 99
            body = json.dumps(meta).encode()
            dict_text = "{'descr': '|S%d', 'fortran_order': False, 'shape': (), }" % len(body)
            pad = (64 - (10 + len(dict_text) + 1) % 64) % 64
            header = dict_text + " " * pad + "\n"
            data = b"\x93NUMPY\x01\x00" + len(header).to_bytes(2, "little") + header.encode() + body
        out.writestr(item, data)
PY
expect_error "model from another version" "format version 99" out.csv "$avmap" synth --model future.npz --audio "$stem/wavfiles/CXYFIA01.wav" -o out.csv

# sweep: one row per configuration, resumable; the flawed utterance skipped with a warning.
sweep() { "$avmap" sweep --stem-e2va news --eval-split train --features lpc --method lms,hmmi "$@"; }
if sweep -N 3,4 -o sweep.csv > sweep1.log 2> sweep1.err && [ "$(wc -l < sweep.csv)" -eq 5 ] &&
   head -1 sweep.csv | grep -q "^speaker,method,features,context,states,mixtures,covariance,seed,.*,cc_MH_train," &&
   grep -q "^NEWS,hmmi,lpc,1,4,1,full,0," sweep.csv && grep -q "warning: sweep: NEWS train: skipping NEWSMA02" sweep1.err &&
   grep -q "ETA" sweep1.log; then
  pass "sweep writes one row per configuration and reports the skipped utterance"
else
  failed "sweep"; cat sweep1.log sweep1.err sweep.csv
fi
cp sweep.csv sweep_first.csv
if sweep -N 3,4,5 -o sweep.csv > sweep2.log 2>&1 && grep -q "6 configurations, 4 already in sweep.csv, 2 to run" sweep2.log &&
   [ "$(grep -c '^\[' sweep2.log)" -eq 2 ] && [ "$(wc -l < sweep.csv)" -eq 7 ] &&
   [ "$(grep -F -x -c -f sweep_first.csv sweep.csv)" -eq 5 ]; then
  pass "sweep resumes: finished configurations are kept as they were and not redone"
else
  failed "sweep resume"; cat sweep2.log
fi
cp sweep.csv sweep_second.csv
if sweep -N 3,4,5 -o sweep.csv > sweep3.log 2>&1 && grep -q "0 to run" sweep3.log && cmp -s sweep.csv sweep_second.csv; then
  pass "a finished sweep runs nothing and leaves its file unchanged"
else
  failed "finished sweep"; cat sweep3.log
fi
grep -v "^NEWS,lms,lpc,1,4," sweep_second.csv > sweep.csv
if sweep -N 3,4,5 -o sweep.csv > sweep4.log 2>&1 && grep -q "1 to run" sweep4.log && grep -q "NEWS lms lpc context=on N=4 M=1 full seed=0: CC" sweep4.log &&
   [ "$(wc -l < sweep.csv)" -eq 7 ]; then
  pass "sweep reruns only the configuration missing from its file"
else
  failed "sweep partial resume"; cat sweep4.log
fi
expect_error "sweep N < 1" "N must be at least 1" new.csv sweep -N 0,3 -o new.csv
expect_error "sweep unknown feature" "unknown feature set 'plp'" new.csv "$avmap" sweep --stem-e2va news --features lpc,plp -o new.csv
expect_error "sweep unknown split" "no split 'valid' in STEM-E2VA (splits: train, test, validation)" new.csv \
  "$avmap" sweep --stem-e2va news --eval-split valid -o new.csv
cp sweep.csv other.csv
if "$avmap" sweep --stem-e2va news --features lpc -N 3 -o other.csv > err.out 2> err.log; then
  failed "sweep onto another grid's file: exit status 0"
elif [ "$(wc -l < err.log)" -eq 1 ] && grep -q "other.csv: this sweep file has other columns" err.log && cmp -s other.csv sweep.csv; then
  pass "sweep onto a file with other columns: one error, the file untouched"
else
  failed "sweep onto another grid's file"; cat err.log
fi

# A configuration that fails (more states than training frames) gets a row saying why; the sweep goes on.
if sweep -N 3,1000000 -o failing.csv > fail1.log 2> fail1.err; then
  failed "sweep with a failing configuration: exit status 0"
elif grep -q "^NEWS,hmmi,lpc,1,1000000,1,full,0,,.*more components than the .* training frames" failing.csv &&
     grep -q "^NEWS,hmmi,lpc,1,3,1,full,0,[0-9]" failing.csv && [ "$(wc -l < failing.csv)" -eq 5 ] &&
     head -1 failing.csv | grep -q ",error$" && grep -q "sweep: 2 configurations failed (their rows in failing.csv say why" fail1.err; then
  pass "a failing configuration: its row gives the error, the others are scored, a non-zero exit"
else
  failed "sweep with a failing configuration"; cat fail1.log fail1.err failing.csv
fi
if sweep -N 3,1000000 -o failing.csv > fail2.log 2> fail2.err; [ $? -ne 0 ] && grep -q "4 configurations, 2 already in failing.csv, 2 to run (2 failed before, retried)" fail2.log &&
   sweep -N 3 -o failing.csv > fail3.log 2>&1 && grep -q "0 to run" fail3.log; then
  pass "a rerun retries the failed configurations only"
else
  failed "sweep retry of failed configurations"; cat fail2.log fail2.err fail3.log
fi

# Speaker normalisation across two speakers: ONE (CXYF's takes) and TWO (DPM's).
mkdir -p two/wavfiles two/matfiles
for take in IA01 IJ01 MA01 MJ02 IS03 NE01 NE02 IA13 IJ14; do
  for pair in ONE:CXYF TWO:DPM; do
    ln -s "$stem/wavfiles/${pair#*:}$take.wav" "two/wavfiles/${pair%:*}$take.wav"
    ln -s "$stem/matfiles/${pair#*:}$take.mat" "two/matfiles/${pair%:*}$take.mat"
  done
done
if "$avmap" -q train --stem-e2va two --speaker ONE --features mfcc -N 3 --method lms-mlpg --normalize speaker -o one.npz &&
   "$avmap" -q --json eval --model one.npz --stem-e2va two --speaker TWO --target-split validation > cross.json 2> cross.err &&
   grep -q '"normalization":{"mode":"speaker","targets":{"TWO":"audio from TWO.s validation split (2 utterances); visual from TWO.s validation split (2 utterances)"}}' cross.json &&
   "$avmap" -q --json eval --model one.npz --stem-e2va two --speaker TWO --unknown-target > blind.json 2> blind.err &&
   grep -q "audio per utterance; visual from the training speakers' average (1 speaker)" blind.json &&
   "$avmap" -q --json eval --model one.npz --stem-e2va two --speaker ONE > own.json 2> own.err &&
   grep -q "the model's statistics of ONE" own.json; then
  pass "a speaker-normalised lms-mlpg model evaluated on another speaker: statistics from its recording, unknown, or the model's own"
else
  failed "speaker-normalised eval"; cat cross.err blind.err own.err
fi
"$avmap" -q train --stem-e2va two --speaker ONE --features mfcc -N 3 --method lms -o plain.npz
# The sweep's adaptation axis: each configuration also adapted to its evaluated speaker on its validation audio; the
# adapted rows are eval --adapt-split's scores (VTLN's included, which reads the evaluated audio again at its warp).
if "$avmap" -q sweep --stem-e2va two --speaker ONE --eval-speaker TWO --adaptation none,cmllr,vtln+cmllr --features mfcc -N 3 \
     --method lms --eval-split test -o adapted_sweep.csv 2> adapted_sweep.err &&
   "$avmap" --json eval --model plain.npz --stem-e2va two --speaker TWO --split test --adapt-split validation \
     --adapt-method vtln+cmllr > adapted_eval.json 2>&1 &&
   /usr/bin/python3 - adapted_sweep.csv adapted_eval.json <<'PY'
import csv, json, sys
rows = {r["speaker"]: r for r in csv.DictReader(open(sys.argv[1]))}
assert set(rows) == {"ONE>TWO", "ONE>TWO~cmllr", "ONE>TWO~vtln+cmllr"}, rows.keys()
j = json.loads(open(sys.argv[2]).read().splitlines()[-1])
for a in ("MH", "MW"):
    assert abs(float(rows["ONE>TWO~vtln+cmllr"][f"cc_{a}_test"]) - j["articulators"][a]["cc"]) < 1e-6, (a, rows, j["articulators"])
assert rows["ONE>TWO~cmllr"]["cc_MH_test"] != rows["ONE>TWO"]["cc_MH_test"]
PY
then
  pass "sweep --adaptation none,cmllr,vtln+cmllr: a row per adaptation, the adapted ones = eval --adapt-split"
else
  failed "sweep --adaptation"; cat adapted_sweep.err; cat adapted_sweep.csv
fi
expect_error "sweep --adapt-method" "give them with --adaptation, not --adapt-method" out.csv \
  "$avmap" sweep --stem-e2va two --speaker ONE --eval-speaker TWO --adapt-method map -o out.csv
expect_error "target statistics for a model that is not normalised" "are for a speaker-normalised model" out.csv \
  "$avmap" eval --model plain.npz --stem-e2va two --speaker TWO --target-split validation -o out.csv
expect_error "an unknown target speaker lists the known ones" "no statistics of speaker 'TWO' (it has ONE)" out.csv \
  "$avmap" synth --model one.npz --audio "$stem/wavfiles/DPMIA13.wav" --target-speaker TWO -o out.csv
if "$avmap" -q sweep --stem-e2va two --speaker ONE,ONE+TWO --eval-speaker ONE,TWO --normalize none,speaker --target-split validation \
     --features mfcc -N 3 --method lms-mlpg,hmmi-mlpg -o cross.csv 2> cross_sweep.err && [ "$(wc -l < cross.csv)" -eq 17 ] &&
   grep -q "^ONE:speaker>TWO@validation,hmmi-mlpg,mfcc,1,3,1,full,0,[0-9]" cross.csv && grep -q "^ONE+TWO>TWO,lms-mlpg," cross.csv; then
  pass "sweep across speakers and normalisations: one row per speaker field and method"
else
  failed "cross-speaker sweep"; cat cross_sweep.err; cut -d, -f1-3 cross.csv
fi

finish
