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

# ---- Second contact (issue 24): a tiny csv-motion corpus to train a bundle on, and hostile corpora. ----
import json, math, os, sys

CHANNELS = [f"{s}_{a}" for s in ("UL", "LL", "LC", "RC") for a in "xyz"]
LAYOUT = {"channels": CHANNELS, "articulators": [{"name": "MH", "plus": "UL_z", "minus": "LL_z"},
                                                 {"name": "MW", "plus": "LC_y", "minus": "RC_y"}]}


def tiny_corpus():
    os.makedirs("tiny", exist_ok=True)
    utterances = []
    for u in range(6):
        seconds, rate = 1.2, 16000
        n = int(seconds * rate)
        # A voiced buzz whose pitch and loudness wander, and lips that follow the loudness.
        samples = [int(6000 * (0.6 + 0.4 * math.sin(2 * math.pi * (0.7 + 0.1 * u) * t / rate)) *
                       math.sin(2 * math.pi * (110 + 20 * u + 15 * math.sin(3 * t / rate)) * t / rate)) for t in range(n)]
        wav(f"tiny/u{u}.wav", rate, samples)
        with open(f"tiny/u{u}.csv", "w") as f:
            f.write(",".join(CHANNELS) + "\n")
            for k in range(int(seconds * 60)):
                t = k / 60.0
                opening = 8 + 4 * math.sin(2 * math.pi * (0.7 + 0.1 * u) * t)
                f.write(",".join(f"{v:.4f}" for v in [0, 0, opening / 2, 0, 0, -opening / 2, 0, 25 + opening / 4, 0, 0, -25 - opening / 4, 0]) + "\n")
        utterances.append({"id": f"u{u}", "audio": f"tiny/u{u}.wav", "motion": f"tiny/u{u}.csv", "speaker": "S1",
                           "split": "train" if u < 4 else ("validation" if u == 4 else "test")})
    manifest = {"name": "tiny", "motion_format": "csv", "motion_rate": 60, "layout": LAYOUT, "utterances": utterances}
    json.dump(manifest, open("tiny.json", "w"))
    for name, bad in [("dotdot", "../X"), ("absolute", "/abs/X"), ("nul", "a\u0000b"), ("formula", "=cmd|x")]:
        m = dict(manifest, utterances=[dict(utterances[0], id=bad)] + utterances[1:])
        json.dump(m, open(f"id_{name}.json", "w"))
    m = dict(manifest, utterances=[dict(utterances[0], id="summary")] + utterances[1:])
    json.dump(m, open("id_summary.json", "w"))
    m = dict(manifest, utterances=[dict(utterances[0], speaker="A+B")] + utterances[1:])
    json.dump(m, open("speaker_plus.json", "w"))
    m = dict(manifest, utterances=[dict(utterances[0], audio="tiny")] + utterances[1:])
    json.dump(m, open("audio_dir.json", "w"))
    m = dict(manifest, utterances=[dict(utterances[0], motion="fifo.csv")] + utterances[1:])
    json.dump(m, open("motion_fifo.json", "w"))
    # No validation split: a default sweep scores on test alone.
    m = dict(manifest, utterances=[dict(u, split="train" if u["split"] != "test" else "test") for u in utterances])
    json.dump(m, open("no_validation.json", "w"))
    open("lengths_max.npy", "wb").write(npy("<i8", "(1,)", i8([2**63 - 1])))


def npy_bytes(text):
    data = text.encode()
    return npy(f"|S{len(data)}", "()", data)


def tamper(model):
    """Bundles made from `model` with one member changed each."""
    with zipfile.ZipFile(model) as z:
        members = {i.filename: z.read(i) for i in z.infolist()}

    def meta_of(image):
        header = struct.unpack("<H", image[8:10])[0]
        return json.loads(image[10 + header:].rstrip(b"\0").decode())

    def array_of(image):
        header = struct.unpack("<H", image[8:10])[0]
        return image[:10 + header], list(struct.unpack("<%dd" % ((len(image) - 10 - header) // 8), image[10 + header:]))

    def write(name, changes):
        with zipfile.ZipFile(name, "w") as z:
            for member, image in members.items():
                z.writestr(member, changes.get(member, image))

    head, values = array_of(members["visual/pca_components.npy"])
    values[3] = float("nan")
    write("nan_pca.npz", {"visual/pca_components.npy": head + f8(values)})
    head, values = array_of(members["visual/pca_mean.npy"])
    values[0] = float("inf")
    write("inf_mean.npz", {"visual/pca_mean.npy": head + f8(values)})
    meta = meta_of(members["meta.npy"])
    for name, key, value in [("rate_1e12", "sample_rate", 1e12), ("frame_1e-9", "frame_rate", 1e-9), ("context_2p32", "context", 2**32 + 3)]:
        m = json.loads(json.dumps(meta))
        m["front_end"][key] = value
        write(f"{name}.npz", {"meta.npy": npy_bytes(json.dumps(m))})
    joint = meta_of(members["mapper/joint/meta.npy"])
    write("states_2p32.npz", {"mapper/joint/meta.npy": npy_bytes(json.dumps(dict(joint, states=2**32 + 4)))})
    # What train writes when a manifest has 12,000 unusable utterances: a header of about 1.5 MB, which must stay readable.
    m = dict(meta, skipped=[{"id": f"x{i:05d}", "reason": "audio x.wav lasts 2.000 s but motion x.csv lasts 1.000 s"} for i in range(12000)])
    write("big_meta.npz", {"meta.npy": npy_bytes(json.dumps(m))})
    # A header that claims a 300 MB string.
    write("huge_string.npz", {"meta.npy": npy("|S300000000", "()", b"{}")})


if len(sys.argv) > 2 and sys.argv[1] == "tamper":
    tamper(sys.argv[2])
else:
    tiny_corpus()
