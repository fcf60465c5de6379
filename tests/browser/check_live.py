"""What the live page drew, against avmap stream (after live_page.mjs).

1. The page's audio: the lip opening it drew (the upper lip point's vertical
   coordinate minus the lower's, MH's axis) against ``avmap stream`` on the very
   PCM the page sent, at the same lag: the same computation, so > 0.9999.
2. The WAV the fake microphone played, at the same lag: the microphone starts
   wherever the browser's capture starts, a fraction of a frame into the file,
   and the mappers' output moves with the analysis phase (a 2.5 ms shift alone
   takes the correlation of a model's MH with itself to about 0.93), so the WAV
   is first aligned with the page's audio (cross-correlation, to the sample) and
   then streamed; > 0.98 required. The unaligned figure is printed too.
3. The dropped file, frame for frame against the WAV's stream: > 0.98.

4. With STEM_E2VA and ID: the measured lips the page drew for that corpus sentence are the corpus's (their opening is
   its MH as avmap.corpus reads it, to the 3 decimals sent).

Usage: check_live.py AVMAP_BINARY MODEL WAV LAG OUT_DIR [STEM_E2VA ID]. Exit 1 on a failed check.
"""
import csv
import io
import json
import subprocess
import sys
import wave
from math import gcd

import numpy as np
from scipy.signal import correlate, resample_poly

avmap, model, wav_path, lag, out = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), sys.argv[5]
failures = []


def check(ok, what):
    print(("ok: " if ok else "FAILED: ") + what)
    if not ok:
        failures.append(what)


def stream_mh(pcm, rate):
    """avmap stream's MH for int16 samples at `rate`, at the test's lag."""
    r = subprocess.run([avmap, "-q", "stream", "--model", model, "--input", "-", "--rate", str(rate), "--lag", str(lag)],
                       input=pcm.astype("<i2").tobytes(), capture_output=True, check=True)
    return np.array([float(row["MH"]) for row in csv.DictReader(io.StringIO(r.stdout.decode()))])


def opening(lips):
    return np.array([np.nan if row is None else row[1] - row[4] for row in lips])


def corr(a, b):
    n = min(len(a), len(b))
    a, b = a[:n], b[:n]
    keep = np.isfinite(a) & np.isfinite(b)
    return float(np.corrcoef(a[keep], b[keep])[0, 1]), int(keep.sum())


with wave.open(wav_path) as w:
    wav_rate = w.getframerate()
    wav = np.frombuffer(w.readframes(w.getnframes()), "<i2").astype(np.int64)
live = json.load(open(f"{out}/live.json"))
page_rate = int(round(live["rate"]))
page_pcm = np.array(live["audio"], dtype=np.int64)
drawn = opening(live["lips"])
summary = {"page_rate": page_rate, "wav_rate": wav_rate, "page_frames": len(drawn)}

# 1. The page draws what the stream computes on its audio.
same, n = corr(drawn, stream_mh(page_pcm, page_rate))
summary["vs_page_audio"] = same
check(same > 0.9999, f"the lip opening drawn = avmap stream on the page's own audio at lag {lag}: correlation {same:.6f} over {n} frames")

# 2. Against the WAV, aligned to where the microphone started.
g = gcd(wav_rate, page_rate)
page_at_wav_rate = resample_poly(page_pcm.astype(float), wav_rate // g, page_rate // g)
head = wav[: 2 * wav_rate].astype(float)
c = correlate(page_at_wav_rate[: 3 * wav_rate], head, mode="full", method="fft")
shift = int(np.argmax(c)) - (len(head) - 1)  # page sample 0 (at the WAV's rate) is WAV sample -shift
aligned = np.concatenate([np.zeros(shift, np.int64), wav]) if shift > 0 else wav[-shift:].copy()
# Chromium's fake capture may begin with digital silence where the file has sound (20 ms of it seen): the WAV as the
# microphone delivered it has that silence too. It matters: one model's MH over the whole sentence correlated 0.73
# with and without those 20 ms.
lead = int(np.argmax(page_pcm != 0)) if np.any(page_pcm != 0) else len(page_pcm)
silent = min(len(aligned), int(round(lead * wav_rate / page_rate)))
aligned[:silent] = 0
summary["leading_silence_ms"] = 1000.0 * lead / page_rate
reference = stream_mh(aligned, wav_rate)
r, n = corr(drawn, reference)
unaligned, _ = corr(drawn, stream_mh(wav, wav_rate))
summary.update({"capture_offset_ms": -1000.0 * shift / wav_rate, "vs_wav_aligned": r, "vs_wav_unaligned": unaligned})
check(r > 0.98, f"the lip opening drawn from the microphone correlates {r:.4f} with avmap stream's MH for the WAV at lag {lag} "
                f"(the capture began {-1000.0 * shift / wav_rate:.1f} ms into the file, silent for its first "
                f"{summary['leading_silence_ms']:.1f} ms; {n} frames; unaligned: {unaligned:.4f})")

# 3. The dropped file, frame for frame.
dropped = opening(json.load(open(f"{out}/file_lips.json")))
r_file, n = corr(dropped, stream_mh(wav, wav_rate))
summary["file_vs_wav"] = r_file
check(r_file > 0.98, f"the dropped file's lip opening correlates {r_file:.5f} with avmap stream's MH, frame for frame ({n} frames)")

# 4. The measured lips of a corpus sentence.
if len(sys.argv) > 7:
    import avmap
    from avmap import corpus
    stem, uid = sys.argv[6], sys.argv[7]
    front_end = json.loads(avmap.load_model(model).front_end)
    truth = corpus.read(stem_e2va=stem, utterances=[uid], features="pp", context=False, front_end=front_end)[0]
    mh = truth["articulators"][:, truth["articulator_names"].index("MH")]
    page = opening(json.load(open(f"{out}/measured.json"))["lips"])
    worst = float(np.max(np.abs(page - mh))) if len(page) == len(mh) else float("inf")
    summary["measured_max_difference_mm"] = worst
    check(worst < 2e-3, f"{uid}'s measured lips drawn are the corpus's: {len(page)} frames, MH within {worst:.4f} mm")

json.dump(summary, open(f"{out}/check.json", "w"), indent=2)
print(json.dumps(summary))
sys.exit(1 if failures else 0)
