#!/usr/bin/env bash
# CLI round trip on a few real STEM-E2VA utterances: train → synth → eval,
# and the bad inputs of train/synth/eval.
# Usage: test_av.sh AVMAP_BINARY WORK_DIR DATA_DIR
set -u
avmap=$1
work=$2
data=$3
rm -rf "$work" && mkdir -p "$work" && cd "$work" || exit 1
source "$(dirname "$0")/lib.sh"
stem=$data/stem-e2va
# Six training utterances of one speaker, as a manifest.
{
  echo '{"name": "mini", "motion_format": "stem-e2va", "utterances": ['
  sep=""
  for id in CXYFIA01 CXYFIA02 CXYFIJ01 CXYFIJ02 CXYFMA01 CXYFMA02; do
    printf '%s{"id": "%s", "audio": "%s/wavfiles/%s.wav", "motion": "%s/matfiles/%s.mat", "speaker": "CXYF", "split": "train"}\n' \
      "$sep" "$id" "$stem" "$id" "$stem" "$id"
    sep=","
  done
  echo ']}'
} > mini.json

if "$avmap" train --manifest mini.json --features lpc --states 5 --method hmmi -o model.npz > train.log 2>&1 && [ -s model.npz ]; then
  pass "train writes a model"
else
  failed "train"; cat train.log
fi
if "$avmap" synth --model model.npz --audio "$stem/wavfiles/CXYFIA01.wav" -o synth.csv > synth.log 2>&1 &&
   head -1 synth.csv | grep -q "pc_1,pc_2,pc_3,pc_4,UL_x" && head -1 synth.csv | grep -q ",MH,MW$" &&
   [ "$(wc -l < synth.csv)" -gt 100 ]; then
  pass "synth writes trajectories with PCA components, marker coordinates and articulators"
else
  failed "synth"; cat synth.log; head -2 synth.csv
fi
if "$avmap" --json eval --model model.npz --manifest mini.json --split train > eval.json 2> eval.log; then
  cc=$(python3 -c "import json; print(json.load(open('eval.json'))['MH']['cc'])")
  if python3 -c "import sys; sys.exit(0 if float('$cc') > 0.5 else 1)"; then
    pass "eval on the training sentences: CC(MH) = $cc, well above chance"
  else
    failed "eval CC(MH) = $cc"
  fi
else
  failed "eval"; cat eval.log
fi

expect_error "N < 1" "--states must be at least 1" out.npz "$avmap" train --manifest mini.json --states 0 -o out.npz
expect_error "unknown feature" "unknown feature set 'plp'" out.npz "$avmap" train --manifest mini.json --features plp -o out.npz
expect_error "missing manifest" "absent.json: no such file" out.npz "$avmap" train --manifest absent.json -o out.npz
expect_error "missing audio" "absent.wav: no such file" out.csv "$avmap" synth --model model.npz --audio absent.wav -o out.csv
python3 - <<'PY'
import struct, wave
with wave.open("short.wav", "wb") as w:
    w.setnchannels(1); w.setsampwidth(2); w.setframerate(16000)
    w.writeframes(struct.pack("<160h", *([1000, -1000] * 80)))
PY
expect_error "too short for the context" "shorter than the ±5-frame context" out.csv "$avmap" synth --model model.npz --audio short.wav -o out.csv
python3 - <<'PY'
import json, zipfile
with zipfile.ZipFile("model.npz") as z, zipfile.ZipFile("future.npz", "w") as out:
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

finish
