#!/usr/bin/env bash
# Crafted files and options against the command line (issue 10, D1–D12): each
# exits non-zero within seconds with one line naming the file (or option)
# and the problem, and leaves no output file. The inputs are generated here.
# Usage: test_hostile.sh AVMAP_BINARY WORK_DIR
set -u
avmap=$1
work=$2
source "$(cd "$(dirname "$0")" && pwd)/lib.sh" || exit 1
rm -rf "$work" && mkdir -p "$work" && cd "$work" || exit 1
quick() { timeout 60 "$@"; }  # "within seconds": a hang fails the case

here=$(cd "$(dirname "$0")" && pwd)
/usr/bin/python3 "$here/make_hostile.py" || exit 1
# Issue 24: a bundle trained on the tiny csv-motion corpus, its tampered copies, and inputs that are not regular files.
quick "$avmap" -q train --manifest tiny.json --features lpc -N 2 --method lms -o model.npz > train.log 2>&1 || { cat train.log; exit 1; }
/usr/bin/python3 "$here/make_hostile.py" tamper model.npz || exit 1
cp tiny/u0.wav copy.wav
mkfifo fifo.wav fifo.csv
ln -s loop.wav loop.wav
echo "0 1 2" > x.ema

# One case per line of hostile_cases.txt: name | expected message | output that must not appear | avmap arguments.
while IFS='|' read -r name message output arguments; do
  [[ -z $name || $name == \#* ]] && continue
  read -r -a args <<< "$arguments"
  expect_error "$name" "$message" "$output" quick "$avmap" "${args[@]}"
done < "$(cd "$(dirname "$0")" && pwd)/hostile_cases.txt"

if cmp -s copy.wav tiny/u0.wav && [ -s good.npz ] && [ -s model.npz ]; then pass "E9: the inputs refused as outputs are intact"
else failed "E9: an input was changed"; fi

# E12: outputs that are not regular files are written through, never replaced (a character device of our own, like
# /dev/null, so that a regression cannot replace the machine's); a symbolic link stays a link.
if mknod null c 1 3 2> /dev/null; then
  if quick "$avmap" -q synth --model model.npz --audio tiny/u0.wav -o null && [ -c null ]; then pass "E12: -o onto a character device writes through it"
  else failed "E12: -o onto a character device"; ls -la null; fi
  ln -s null to-null
  if quick "$avmap" -q synth --model model.npz --audio tiny/u0.wav -o to-null && [ -L to-null ] && [ -c null ]; then pass "E12: -o onto a symbolic link to a device"
  else failed "E12: -o onto a symbolic link to a device"; ls -la to-null null; fi
else
  echo "note: mknod is not allowed here; the device case runs on /proc/self/fd/1 only"
fi
if quick "$avmap" -q synth --model model.npz --audio tiny/u0.wav -o /proc/self/fd/1 > through.csv && [ -f through.csv ] &&
   head -1 through.csv | grep -q "^frame,time,pc_1"; then pass "E12: -o /proc/self/fd/1 writes through to standard output"
else failed "E12: -o /proc/self/fd/1"; fi
echo old > real.csv && ln -s real.csv link.csv
if quick "$avmap" -q synth --model model.npz --audio tiny/u0.wav -o link.csv && [ -L link.csv ] && head -1 real.csv | grep -q "^frame"; then
  pass "E12: -o onto a symbolic link to a file replaces the file, keeps the link"
else failed "E12: -o onto a symbolic link to a file"; ls -la link.csv real.csv; fi

# E13: standard output on a full device: every command that prints results fails, with one line.
for command in "synth --model model.npz --audio tiny/u0.wav" "eval --model model.npz --manifest tiny.json" \
               "features --audio tiny/u0.wav --set lpc" "corpus scan --manifest tiny.json" "sweep --manifest tiny.json --list -o list.csv"; do
  read -r -a args <<< "$command"
  if quick "$avmap" "${args[@]}" > /dev/full 2> full.err; then failed "E13: ${args[0]} onto /dev/full: exit status 0"
  elif [ "$(wc -l < full.err)" -eq 1 ] && grep -q "cannot write standard output: No space left on device" full.err; then pass "E13: ${args[0]} onto /dev/full"
  else failed "E13: ${args[0]} onto /dev/full: message"; cat full.err; fi
done

# E14: SIGTERM while stream writes -o: nothing is left, neither the output nor its temporary.
mkfifo pcm.fifo
"$avmap" -q stream --model model.npz --input - --rate 16000 -o streamed.csv < pcm.fifo 2> stream.err &
pid=$!
exec 3> pcm.fifo
tail -c +45 tiny/u0.wav | head -c 64000 >&3
sleep 1
kill -TERM "$pid"; wait "$pid"; status=$?
exec 3>&-
if [ "$status" -eq 143 ] && [ ! -e streamed.csv ] && [ -z "$(ls -A | grep -e '^\.streamed.csv.tmp')" ]; then pass "E14: SIGTERM during stream -o leaves nothing"
else failed "E14: SIGTERM during stream -o (status $status)"; ls -la; fi

# E15: a hung ffmpeg (a stand-in that never reads): SIGTERM kills it and removes every temporary; with a time limit the
# render fails by itself, likewise leaving nothing.
mkdir -p hung-bin
printf '#!/bin/sh\nexec sleep 300 # avmap-hung-ffmpeg\n' > hung-bin/ffmpeg && chmod +x hung-bin/ffmpeg
PATH="$PWD/hung-bin:$PATH" "$avmap" -q render --model model.npz --audio tiny/u0.wav -o hung.mp4 2> hung.err &
pid=$!
sleep 2
kill -TERM "$pid"; wait "$pid"; status=$?
sleep 0.3
left=$(ls -A | grep -e '^\.hung.mp4' -e 'ffmpeg-log'; ls /tmp | grep "^avmap-render-$pid-")
if [ "$status" -eq 143 ] && [ -z "$left" ] && ! pgrep -f avmap-hung-ffmpeg > /dev/null; then pass "E15: SIGTERM during render with a hung ffmpeg leaves nothing"
else failed "E15: SIGTERM during render (status $status): $left"; pkill -f avmap-hung-ffmpeg; fi
if AVMAP_FFMPEG_TIMEOUT=2 PATH="$PWD/hung-bin:$PATH" quick "$avmap" -q render --model model.npz --audio tiny/u0.wav -o hung.mp4 2> hung.err; then
  failed "E15: a hung ffmpeg: exit status 0"
elif grep -q "ffmpeg took no frame for 2 s" hung.err && [ -z "$(ls -A | grep -e '^\.hung.mp4' -e 'ffmpeg-log' -e '^hung.mp4$')" ] &&
     ! pgrep -f avmap-hung-ffmpeg > /dev/null; then
  pass "E15: a hung ffmpeg is killed after the time limit, nothing left"
else failed "E15: a hung ffmpeg"; cat hung.err; pkill -f avmap-hung-ffmpeg; fi

# E16: a relative output name with a colon is a file for ffmpeg, not a protocol.
if quick "$avmap" -q render --model model.npz --audio tiny/u0.wav --frames 2 -o '12:30.png' 2> colon.err && [ -s '12:30.png' ]; then
  pass "E16: render -o 12:30.png"
else failed "E16: render -o 12:30.png"; cat colon.err; fi

# E17: CSV text fields are quoted (RFC 4180) and neutralised against spreadsheet formulas.
cp tiny/u0.wav 'a"b.wav' && cp tiny/u1.wav '=c.wav'
if quick "$avmap" -q synth --model model.npz --audio 'a"b.wav' --audio '=c.wav' --out-dir quoted > quoted.log 2>&1 && /usr/bin/python3 - <<'PY'
import csv, sys
rows = list(csv.DictReader(open("quoted/summary.csv")))
sys.exit(0 if [r["utterance"] for r in rows] == ['a"b', "'=c"] and [r["source"] for r in rows] == ['a"b.wav', "'=c.wav"] else 1)
PY
then pass "E17: synth's summary quotes a quote and neutralises a leading ="
else failed "E17: CSV quoting"; cat quoted.log quoted/summary.csv; fi

# E18: a WAV on standard input given --rate (raw PCM) is refused, not decoded as samples.
if quick "$avmap" -q stream --model model.npz --input - --rate 16000 < tiny/u0.wav > wav-raw.csv 2> wav-raw.err; then
  failed "E18: a WAV as raw PCM: exit status 0"
elif grep -q "standard input: the input starts with a WAV (RIFF) header, not raw PCM" wav-raw.err; then pass "E18: a WAV on standard input with --rate"
else failed "E18: a WAV as raw PCM: message"; cat wav-raw.err; fi

# E19: what train writes for a manifest with 12,000 unusable utterances (a 1.5 MB header) stays readable.
if quick "$avmap" -q synth --model big_meta.npz --audio tiny/u0.wav -o big.csv 2> big.err && [ -s big.csv ]; then pass "E19: a bundle with a 1.5 MB header loads"
else failed "E19: a bundle with a large header"; cat big.err; fi

# D12: a writer killed inside the atomic write leaves a temporary file; the next write removes it.
touch .model.npz.tmp-4194305-deadbeef
if quick "$avmap" -q hmm fit --data good.npz -N 2 -o model.npz > fit.log 2>&1 && [ -s model.npz ] && [ ! -e .model.npz.tmp-4194305-deadbeef ]; then
  pass "D12: the stale temporary file of a killed write is removed by the next write"
else
  failed "D12"; cat fit.log; ls -la
fi
finish
