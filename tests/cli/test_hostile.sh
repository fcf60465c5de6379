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

/usr/bin/python3 - <<'PY'
import struct, wave, zipfile, zlib

def npy(descr, shape, payload):
    d = "{'descr': '%s', 'fortran_order': False, 'shape': %s, }" % (descr, shape)
    d += " " * ((64 - (10 + len(d) + 1) % 64) % 64) + "\n"
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(d)) + d.encode() + payload

def f8(values): return struct.pack("<%dd" % len(values), *values)
def i8(values): return struct.pack("<%dq" % len(values), *values)

frames = [float(t % 7) + 0.1 * (t % 3) for t in range(400)]
with zipfile.ZipFile("d1.npz", "w") as z:  # D1: lengths that overflow when summed
    z.writestr("X.npy", npy("<f8", "(200, 2)", f8(frames)))
    z.writestr("lengths.npy", npy("<i8", "(3,)", i8([2**63 - 1, 2**63 - 1, 202])))
with zipfile.ZipFile("good.npz", "w") as z:
    z.writestr("X.npy", npy("<f8", "(200, 2)", f8(frames)))
with zipfile.ZipFile("bomb.npz", "w", zipfile.ZIP_DEFLATED) as z:  # D5: 512 MiB of zeros in about half a MiB
    z.writestr("X.npy", npy("<f8", "(33554432, 2)", bytes(512 << 20)))
open("dtype.npy", "wb").write(npy("<fX", "(200, 2)", f8(frames)))                       # D8
open("overflow.npy", "wb").write(npy("<f8", "(274177, 67280421310721)", f8(frames)))     # D8
open("huge.npy", "wb").write(npy("<f8", "(2305843009213693952, 1)", f8(frames)))         # D8
for name, text in [("l1e19.txt", "1e19\n"), ("l1e300.txt", "1e300\n"), ("lmax.txt", "9223372036854775807\n")]:  # D9
    open(name, "w").write(text)

def wav(name, rate, samples, width=2):
    with wave.open(name, "wb") as w:
        w.setnchannels(1); w.setsampwidth(width); w.setframerate(rate)
        w.writeframes(struct.pack("<%dh" % len(samples), *samples))
wav("one.wav", 48000, [1000])                                      # D2: resamples to 0 samples
data = open("one.wav", "rb").read()
open("rate.wav", "wb").write(data[:24] + struct.pack("<II", 2**31 - 1, (2**31 - 1) * 2) + data[32:])  # D2: 2^31 − 1 Hz
# D10: IEEE float WAV with a NaN
pcm = struct.pack("<1600f", *([0.1] * 800 + [float("nan")] + [0.1] * 799))
fmt_chunk = struct.pack("<HHIIHH", 3, 1, 16000, 64000, 4, 32)
open("nan.wav", "wb").write(b"RIFF" + struct.pack("<I", 4 + 24 + 8 + len(pcm)) + b"WAVE" + b"fmt " + struct.pack("<I", 16) + fmt_chunk
                            + b"data" + struct.pack("<I", len(pcm)) + pcm)
wav("speech.wav", 16000, [int(3000 * ((t // 40) % 2 * 2 - 1)) for t in range(16000)])

# D3, D4: STEM-E2VA-like MAT files, 100 × 42 at 250 Hz (0.4 s), for a manifest.
def mat(rows, data_rows, compress, cut=False, corrupt=False):
    name = b"NEWSIA01"
    m = struct.pack("<IIII", 6, 8, 6, 0) + struct.pack("<IIii", 5, 8, rows, 42)
    m += struct.pack("<II", 1, len(name)) + name + b"\0" * ((8 - len(name) % 8) % 8)
    m += struct.pack("<II", 9, 8 * data_rows * 42) + f8([10.0 + 0.01 * i for i in range(data_rows * 42)])
    element = struct.pack("<II", 14, len(m)) + m
    head = b"MATLAB 5.0 MAT-file, crafted".ljust(116) + b"\0" * 8 + b"\x00\x01IM"
    if not compress:
        return head + element
    z = bytearray(zlib.compress(element))
    if cut: z = z[: len(z) // 2]
    if corrupt:
        z[len(z) // 3] ^= 0x5A; z[len(z) // 3 + 1] ^= 0xA5
    return head + struct.pack("<II", 15, len(z)) + bytes(z)
open("cut.mat", "wb").write(mat(100, 100, True, cut=True))
open("corrupt.mat", "wb").write(mat(100, 100, True, corrupt=True))
open("dims.mat", "wb").write(mat(200, 100, False))
wav("short.wav", 16000, [100 * ((t % 50) - 25) for t in range(6400)])  # 0.4 s
PY

expect_error "D1: lengths that overflow" "d1.npz: sequence 0 has length 9223372036854775807" out.npz quick "$avmap" hmm fit --data d1.npz -N 2 -o out.npz
expect_error "D2: 1 sample at 48 kHz" "one.wav: the audio is empty at 16000 Hz" out.csv quick "$avmap" features --audio one.wav --set lpc -o out.csv
expect_error "D2: 2^31 − 1 Hz" "rate.wav: sample rate 2147483647 Hz is outside" out.csv quick "$avmap" features --audio rate.wav --set lpc -o out.csv
for case in cut:truncated corrupt:corrupt dims:"dimensions claim 8400 elements, but its real part holds 4200"; do
  file=${case%%:*} message=${case#*:}
  printf '{"motion_format": "stem-e2va", "utterances": [{"id": "u", "audio": "short.wav", "motion": "%s.mat"}]}' "$file" > "$file.json"
  expect_error "D3/D4: MAT $file" "$file.mat: .*$message" out.csv quick "$avmap" features --manifest "$file.json" --utterance u --set visual -o out.csv
done
expect_error "D5: zip bomb" "bomb.npz: member 'X.npy' claims 536871040 bytes" out.npz quick "$avmap" hmm fit --data bomb.npz -N 2 -o out.npz
expect_error "D6: N = 10^9" "N·M ≤ 200" out.npz quick "$avmap" hmm fit --data good.npz -N 1000000000 -o out.npz
expect_error "D6: M = 10^6" "N·M ≤ 200" out.npz quick "$avmap" hmm fit --data good.npz -N 2 -M 1000000 -o out.npz
expect_error "D6: N = 201 on 200 frames" "N = 201 states × M = 1 mixtures is more components than the 200 training frames" out.npz \
  quick "$avmap" hmm fit --data good.npz -N 201 -o out.npz
expect_error "D8: N = M = 65536" "N·M ≤ 200" out.npz quick "$avmap" hmm fit --data good.npz -N 65536 -M 65536 -o out.npz
expect_error "D8: dtype <fX" "dtype.npy: unsupported dtype '<fX'" out.npz quick "$avmap" hmm fit --data dtype.npy -N 2 -o out.npz
expect_error "D8: overflowing shape" "overflow.npy: shape (274177, 67280421310721) of '<f8' claims more elements than can be addressed" out.npz \
  quick "$avmap" hmm fit --data overflow.npy -N 2 -o out.npz
expect_error "D8: shape (2^61, 1)" "huge.npy: shape (2305843009213693952, 1)" out.npz quick "$avmap" hmm fit --data huge.npy -N 2 -o out.npz
for f in l1e19 l1e300 lmax; do
  expect_error "D9: lengths $f" "$f.txt: length .* is not a positive integer of at most 2^53" out.npz \
    quick "$avmap" hmm fit --data good.npz --lengths "$f.txt" -N 2 -o out.npz
done
expect_error "D10: NaN in a float WAV" "nan.wav: sample 800 (0.050 s) is NaN or infinite" out.csv quick "$avmap" features --audio nan.wav --set lpc -o out.csv
expect_error "D11: --variance-floor -1" "the variance floor must be finite and ≥ 0" out.npz quick "$avmap" hmm fit --data good.npz -N 2 --variance-floor -1 -o out.npz
expect_error "D11: --variance-floor nan" "the variance floor must be finite and ≥ 0" out.npz quick "$avmap" hmm fit --data good.npz -N 2 --variance-floor nan -o out.npz
expect_error "D11: --diagonal-prior -1" "the diagonal prior must be finite and ≥ 0" out.npz quick "$avmap" hmm fit --data good.npz -N 2 --diagonal-prior -1 -o out.npz

# D12: a writer killed inside the atomic write leaves a temporary file; the next write removes it.
touch .model.npz.tmp-4194305-deadbeef
if quick "$avmap" -q hmm fit --data good.npz -N 2 -o model.npz > fit.log 2>&1 && [ -s model.npz ] && [ ! -e .model.npz.tmp-4194305-deadbeef ]; then
  pass "D12: the stale temporary file of a killed write is removed by the next write"
else
  failed "D12"; cat fit.log; ls -la
fi
finish
