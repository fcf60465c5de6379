#!/usr/bin/env bash
# avmap render on real STEM-E2VA utterances: an MP4 with one H.264 video and
# one AAC audio stream of the sentence's duration, whose front view's lip
# opening in pixels follows the MH that `avmap synth` gives for the same model
# and audio (decoded from the MP4; no stored video); GIF and PNG contact
# sheet; audio below the model's rate (used, with a warning); and the clear errors (no ffmpeg, truth
# of another length, unknown file type), none leaving a file behind.
# Usage: test_render.sh AVMAP_BINARY WORK_DIR DATA_DIR
set -u
avmap=$1
work=$2
data=$3
source "$(cd "$(dirname "$0")" && pwd)/lib.sh" || exit 1
enter_corpus_work "$data" "$work"
mkdir -p out
stem=$data/stem-e2va
train=CXYFIA01,CXYFIJ02,CXYFMA03,CXYFMJ04,CXYFIS05,CXYFMS06,CXYFIA07,CXYFIJ08
"$avmap" -q train --stem-e2va "$stem" --utterance "$train" --features mfcc -N 6 --iterations 15 --method hmmi -o hmmi.npz &&
  "$avmap" -q train --stem-e2va "$stem" --utterance "$train" --features mfcc -N 6 --iterations 15 --method rhmm -o rhmm.npz ||
  { failed "training the models"; finish; exit 1; }

# MP4 with the measured lips and an overlay.
if "$avmap" --json render --model hmmi.npz --stem-e2va "$stem" --utterance CXYFNE14 --method-overlay rhmm.npz -o out/r.mp4 > render.json &&
   grep -q '"audio":true' render.json && grep -q '"tracks":3' render.json; then
  pass "render writes an MP4 with three tracks and the audio"
else
  failed "render MP4"; cat render.json
fi
ffprobe -v error -show_entries stream=codec_type,codec_name,duration -of csv=p=0 out/r.mp4 > streams.csv
wav_seconds=$(/usr/bin/python3 -c "import wave,sys; w=wave.open(sys.argv[1]); print(w.getnframes()/w.getframerate())" "$stem/wavfiles/CXYFNE14.wav")
if /usr/bin/python3 - streams.csv "$wav_seconds" render.json <<'PY'
import csv, json, sys
rows = list(csv.reader(open(sys.argv[1])))
wav, r = float(sys.argv[2]), json.loads(open(sys.argv[3]).read())
video = [x for x in rows if x[1] == "video"]
audio = [x for x in rows if x[1] == "audio"]
assert len(video) == 1 and len(audio) == 1, rows
assert video[0][0] == "h264" and audio[0][0] == "aac", rows
assert abs(float(video[0][2]) - r["frames"] / r["frame_rate"]) < 1.5 / r["frame_rate"], (video, r)
assert abs(float(video[0][2]) - wav) < 0.05 and abs(float(audio[0][2]) - wav) < 0.05, (rows, wav)
PY
then pass "the MP4 has one H.264 and one AAC stream of the sentence's duration"; else failed "MP4 streams"; cat streams.csv; fi

# The predicted contour (red) in the decoded frames against synth's MH for the same model and audio.
"$avmap" synth --model hmmi.npz --audio "$stem/wavfiles/CXYFNE14.wav" -o synth.csv
ffmpeg -v error -i out/r.mp4 -f rawvideo -pix_fmt rgb24 frames.rgb
if /usr/bin/python3 - frames.rgb synth.csv <<'PY'
import csv, sys
import numpy as np
w, h = 960, 720
frames = np.fromfile(sys.argv[1], dtype=np.uint8).reshape(-1, h, w, 3).astype(int)
mh = np.array([float(r["MH"]) for r in csv.DictReader(open(sys.argv[2]))])
assert len(frames) == len(mh), (len(frames), len(mh))
top, bottom = h // 18, h // 18 + (h - h // 18) * 3 // 5
band = frames[:, top:bottom, int(0.47 * w / 2):int(0.53 * w / 2)]  # the front view's centre, where UL and LL are
red = (band[..., 0] > 180) & (band[..., 1] < 120) & (band[..., 2] < 110)
rows = np.arange(band.shape[1])
opening = np.array([rows[m.any(1)].max() - rows[m.any(1)].min() if m.any() else 0 for m in red])
cc = np.corrcoef(opening, mh)[0, 1]
print(f"lip opening in pixels against MH: CC {cc:.4f} over {len(mh)} frames, {opening.min()}..{opening.max()} px")
assert cc > 0.98, cc
PY
then pass "the drawn lip opening follows the predicted MH"; else failed "lip opening against MH"; fi

# GIF (no sound) and a PNG contact sheet, from --audio with --truth.
if "$avmap" -q render --model hmmi.npz --audio "$stem/wavfiles/CXYFNE14.wav" --truth "$stem/matfiles/CXYFNE14.mat" -o out/r.gif &&
   [ "$(ffprobe -v error -show_entries stream=codec_name -of csv=p=0 out/r.gif)" = gif ]; then
  pass "render writes a GIF"
else failed "render GIF"; fi
if "$avmap" -q render --model hmmi.npz --audio "$stem/wavfiles/CXYFNE14.wav" --frames 4 -o out/sheet.png &&
   [ "$(ffprobe -v error -show_entries stream=width,height -of csv=p=0 out/sheet.png)" = "964,724" ]; then
  pass "render writes a 2×2 contact sheet"
else failed "render PNG"; ffprobe -v error -show_entries stream=width,height -of csv=p=0 out/sheet.png; fi

# Errors.
expect_error "render without ffmpeg" "ffmpeg was not found" out/x.mp4 \
  env PATH=/nonexistent "$avmap" render --model hmmi.npz --audio "$stem/wavfiles/CXYFNE14.wav" -o out/x.mp4
# A csv truth (the layout's channels in its header, its rate given) and a MOCHA truth for this STEM-E2VA model.
if "$avmap" -q features --stem-e2va "$stem" --utterance CXYFNE14 --set visual -o truth.csv &&
   "$avmap" -q render --model hmmi.npz --audio "$stem/wavfiles/CXYFNE14.wav" --truth truth.csv --truth-rate 60 --frames 4 -o out/csv.png &&
   [ -s out/csv.png ]; then
  pass "render --truth FILE.csv --truth-rate 60: the csv format from the name"
else failed "render with a csv truth"; fi
rm -f out/csv.png
expect_error "render with a MOCHA truth for a STEM-E2VA model" "is mocha motion, whose visual vector (UL_x,UL_y,LL_x,LL_y,LI_x,LI_y,UI_x,UI_y) is not the model's" \
  out/x.png "$avmap" render --model hmmi.npz --audio "$data/fixtures/mocha-timit/fsew0_001.wav" --truth "$data/fixtures/mocha-timit/fsew0_001.ema" -o out/x.png
expect_error "render with a truth of another length" "CXYFNE01.mat" out/x.mp4 \
  "$avmap" render --model hmmi.npz --audio "$stem/wavfiles/CXYFNE14.wav" --truth "$stem/matfiles/CXYFNE01.mat" -o out/x.mp4
/usr/bin/python3 - "$stem/wavfiles/CXYFNE14.wav" low.wav <<'PY'
import sys, wave
import numpy as np
with wave.open(sys.argv[1]) as w:
    x = np.frombuffer(w.readframes(w.getnframes()), dtype=np.int16)
with wave.open(sys.argv[2], "wb") as out:
    out.setnchannels(1); out.setsampwidth(2); out.setframerate(8000)
    out.writeframes(x[::6].tobytes())
PY
# One policy for audio below the model's rate, in render, synth and stream: used, with one warning naming it.
for command in "render --model hmmi.npz --audio low.wav --frames 1 -o out/low.png" "synth --model hmmi.npz --audio low.wav -o low.csv" \
               "stream --model hmmi.npz --input low.wav -o low-stream.csv"; do
  read -r -a args <<< "$command"
  if "$avmap" -q "${args[@]}" > low.out 2> low.err && [ "$(grep -c "warning: ${args[0]}: low.wav is sampled at 8000 Hz, below the 16000 Hz analysis rate" low.err)" -eq 1 ] &&
     [ -s "${args[-1]}" ]; then
    pass "${args[0]} of audio below the model's rate: written, with one warning"
  else
    failed "${args[0]} of audio below the model's rate"; cat low.err
  fi
done
expect_error "render to an unknown file type" "unknown video file type" out/x.avi \
  "$avmap" render --model hmmi.npz --audio "$stem/wavfiles/CXYFNE14.wav" -o out/x.avi
expect_error "render of a model that is not one" "nope.npz" out/x.mp4 \
  "$avmap" render --model nope.npz --audio "$stem/wavfiles/CXYFNE14.wav" -o out/x.mp4
if [ -z "$(ls -A out | grep -v -x -e r.mp4 -e r.gif -e sheet.png -e low.png)" ]; then pass "nothing else left in the output folder"
else failed "left files: $(ls -A out)"; fi
finish
