#!/usr/bin/python3
"""Writes the crafted inputs of tests/cli/hostile_cases.txt (issue 10, D1–D12) into the
current folder; standard library only."""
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
for name in ("cut", "corrupt", "dims"):
    open(f"{name}.json", "w").write('{"motion_format": "stem-e2va", "utterances": [{"id": "u", "audio": "short.wav", "motion": "%s.mat"}]}' % name)
open("two.csv", "w").write("1,2\n3,4\n")
# D5: a stored member whose size fields claim 3 GiB.
data = bytearray(open("good.npz", "rb").read())
for at in range(len(data) - 4):
    signature = bytes(data[at:at + 4])
    if signature == b"PK\x03\x04": data[at + 22:at + 26] = struct.pack("<I", 3 << 30)
    if signature == b"PK\x01\x02": data[at + 24:at + 28] = struct.pack("<I", 3 << 30)
open("claims.npz", "wb").write(bytes(data))
