#!/usr/bin/env bash
# CLI round trip on a few real STEM-E2VA utterances: train → synth → eval,
# and the bad inputs of train/synth/eval.
# Usage: test_av.sh AVMAP_BINARY WORK_DIR DATA_DIR
set -u
avmap=$1
work=$2
data=$3
source "$(cd "$(dirname "$0")" && pwd)/lib.sh" || exit 1
rm -rf "$work" && mkdir -p "$work" && cd "$work" || exit 1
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

# sweep: one row per configuration, resumable.
sweep() { "$avmap" sweep --manifest mini.json --eval-splits train --features lpc --methods lms,hmmi "$@"; }
if sweep -N 3,4 -o sweep.csv > sweep1.log 2>&1 && [ "$(wc -l < sweep.csv)" -eq 5 ] &&
   head -1 sweep.csv | grep -q "^speaker,method,features,context,states,mixtures,covariance,seed,.*,cc_MH_train," &&
   grep -q "^CXYF,hmmi,lpc,1,4,1,full,0," sweep.csv; then
  pass "sweep writes one row per configuration"
else
  failed "sweep"; cat sweep1.log sweep.csv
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
grep -v "^CXYF,lms,lpc,1,4," sweep_second.csv > sweep.csv
if sweep -N 3,4,5 -o sweep.csv > sweep4.log 2>&1 && grep -q "1 to run" sweep4.log && grep -q "CXYF,lms,lpc,1,4,1,full,0: CC" sweep4.log &&
   [ "$(wc -l < sweep.csv)" -eq 7 ]; then
  pass "sweep reruns only the configuration missing from its file"
else
  failed "sweep partial resume"; cat sweep4.log
fi
expect_error "sweep N < 1" "N must be at least 1" new.csv sweep -N 0,3 -o new.csv
expect_error "sweep unknown feature" "unknown feature set 'plp'" new.csv "$avmap" sweep --manifest mini.json --features lpc,plp -o new.csv
cp sweep.csv other.csv
if "$avmap" sweep --manifest mini.json --features lpc -N 3 -o other.csv > err.out 2> err.log; then
  failed "sweep onto another grid's file: exit status 0"
elif [ "$(wc -l < err.log)" -eq 1 ] && grep -q "other.csv: this sweep file has other columns" err.log && cmp -s other.csv sweep.csv; then
  pass "sweep onto a file with other columns: one error, the file untouched"
else
  failed "sweep onto another grid's file"; cat err.log
fi

finish
