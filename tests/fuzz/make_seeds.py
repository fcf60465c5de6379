#!/usr/bin/python3
"""Writes the fuzzers' seed corpora (tests/fuzz/corpus/<harness>/): small, valid
inputs of every format, made here from nothing but numbers (no corpus data).
Usage: make_seeds.py AVMAP_BINARY   (the binary trains the seed models)"""
import io, json, os, shutil, struct, subprocess, sys, tempfile, wave, zipfile, zlib
import numpy as np

here = os.path.dirname(os.path.abspath(__file__))
avmap = sys.argv[1]
out = os.path.join(here, "corpus")
shutil.rmtree(out, ignore_errors=True)

def put(harness, name, data):
    os.makedirs(os.path.join(out, harness), exist_ok=True)
    with open(os.path.join(out, harness, name), "wb") as f:
        f.write(data if isinstance(data, bytes) else data.encode())

def npy(a, version=None):
    b = io.BytesIO()
    np.lib.format.write_array(b, a, version=version)
    return b.getvalue()

def npz(members, compressed=False):
    b = io.BytesIO()
    with zipfile.ZipFile(b, "w", zipfile.ZIP_DEFLATED if compressed else zipfile.ZIP_STORED) as z:
        for name, data in members.items():
            z.writestr(name + ".npy", data)
    return b.getvalue()

rng = np.random.default_rng(3)
# .npy
put("fuzz_npy", "f8.npy", npy(rng.normal(size=(2, 3))))
put("fuzz_npy", "i8.npy", npy(np.arange(4, dtype="<i8")))
put("fuzz_npy", "f4_fortran.npy", npy(np.asfortranarray(rng.normal(size=(3, 2)).astype("<f4"))))
put("fuzz_npy", "bytes.npy", npy(np.array(b'{"format": "x"}')))
put("fuzz_npy", "v2.npy", npy(np.ones((2, 2)), version=(2, 0)))
put("fuzz_npy", "bool.npy", npy(np.array([True, False])))

# Text sequences and lengths
put("fuzz_sequences", "frames.csv", "# x, y\nx,y\n1,2\n3,4\n\n5,6\n7,8\n9 10\n")
put("fuzz_sequences", "lengths.txt", "3\n2\n5\n")
put("fuzz_sequences", "semicolons.txt", "1;2;3\n4;5;6\n")

# Manifests
put("fuzz_manifest", "mocha.json", json.dumps({"name": "m", "motion_format": "mocha", "speaker": "s",
    "utterances": [{"id": "a", "audio": "a.wav", "motion": "a.ema", "split": "train"}]}))
put("fuzz_manifest", "csv.json", json.dumps({"motion_format": "csv", "motion_rate": 60,
    "layout": {"channels": ["UL_y", "LL_y"], "articulators": [{"name": "MH", "plus": "UL_y", "minus": "LL_y"}]},
    "utterances": [{"id": "t", "audio": "t.wav", "motion": "t.csv", "speaker": "S1", "text": "x", "take": "1", "split": "test"}]}))
put("fuzz_manifest", "mview.json", json.dumps({"motion_format": "mview", "utterances": [{"id": "m", "motion": "m.mat"}]}))

# Text motion: MOCHA EMA (time, flag, 20 values), XRMB (time µs + 16 values, 1000000 = missing), marker CSV
ema = "".join(" ".join(f"{v:.4f}" for v in [0.002 * t, 1] + list(rng.normal(size=20) * 100)) + "\n" for t in range(6))
put("fuzz_motion_text", "mocha.ema", ema)
txy = "".join("\t".join([str(int(t * 6868))] + [str(1000000 if (t + c) % 9 == 0 else int(v)) for c, v in enumerate(rng.normal(size=16) * 5000)]) + "\n" for t in range(6))
put("fuzz_motion_text", "xrmb.txy", txy)
put("fuzz_motion_text", "markers.csv", "UL_y,LL_y,LC_x\n" + "".join(f"{5 + t},{-5 - t},{25 - t}\n" for t in range(5)) + "1,nan,3\n")

# MAT v5: a STEM-E2VA-like double matrix (plain and compressed), and an MVIEW-like struct array
def element(t, data):
    e = struct.pack("<II", t, len(data)) + data
    return e + b"\0" * ((8 - len(e) % 8) % 8)
def matrix(cls, dims, name, body):
    sub = element(6, struct.pack("<II", cls, 0)) + element(5, struct.pack("<%di" % len(dims), *dims)) + element(1, name)
    return element(14, sub + body)
def double_matrix(name, a):
    a = np.asarray(a, dtype="<f8")
    return matrix(6, a.shape, name, element(9, a.tobytes(order="F")))
def char_matrix(name, text):
    return matrix(4, (1, len(text)), name, element(4, text.encode("utf-16-le")))
head = b"MATLAB 5.0 MAT-file, avmap fuzz seed".ljust(116) + b"\0" * 8 + b"\x00\x01IM"
stem = double_matrix(b"CXYFIA01", rng.normal(size=(3, 42)) * 10 + 50)
put("fuzz_mat", "stem.mat", head + stem)
z = zlib.compress(stem)
put("fuzz_mat", "stem_compressed.mat", head + struct.pack("<II", 15, len(z)) + z)
names = [b"NAME", b"SRATE", b"SIGNAL"]
width = 8
fields = element(5, struct.pack("<i", width)) + element(1, b"".join(n.ljust(width, b"\0") for n in names))
items = b""
for sensor, rate, shape in (("AUDIO", 44100.0, (20, 1)), ("UL", 100.0, (2, 6)), ("LL", 100.0, (2, 6))):
    items += char_matrix(b"", sensor) + double_matrix(b"", [[rate]]) + double_matrix(b"", rng.normal(size=shape))
struct_array = matrix(2, (1, 3), b"F01", fields + items)
put("fuzz_mat", "mview.mat", head + struct_array)

# Feature-cache entries for the default front end (11 frames of 60/s) and the STEM-E2VA layout
frames = 11
cache = {"pp": rng.normal(size=(frames, 2)), "lpc": rng.normal(size=(frames, 12)), "lsf": rng.uniform(0, 3, (frames, 12)),
         "mfcc": rng.normal(size=(frames, 12)), "pcbf": rng.normal(size=(frames, 12)), "visual": rng.normal(size=(frames, 12)),
         "durations": np.array([[frames / 60, frames / 60 + 0.01]])}
put("fuzz_feature_cache", "entry.npz", npz({k: npy(v) for k, v in cache.items()}))

# .npz: avmap's own files, trained here on generated numbers: a GMM-HMM and an audio-visual bundle.
with tempfile.TemporaryDirectory() as tmp:
    data = rng.normal(size=(40, 2)) + np.repeat([[0, 0], [4, 4]], 20, axis=0)
    with open(os.path.join(tmp, "x.csv"), "w") as f:
        f.write("".join(f"{a},{b}\n" for a, b in data))
    subprocess.run([avmap, "-q", "hmm", "fit", "--data", os.path.join(tmp, "x.csv"), "-N", "2", "-o", os.path.join(tmp, "model.npz")], check=True)
    put("fuzz_npz", "model.npz", open(os.path.join(tmp, "model.npz"), "rb").read())
    # A tiny corpus: buzz whose loudness follows the mouth opening of a two-marker CSV.
    rate, seconds = 16000, 0.6
    t = np.arange(int(rate * seconds)) / rate
    opening = 0.5 + 0.4 * np.sin(2 * np.pi * 3 * t)
    audio = 0.3 * opening * np.sign(np.sin(2 * np.pi * 120 * t)) + 0.01 * rng.normal(size=t.size)
    with wave.open(os.path.join(tmp, "u.wav"), "wb") as w:
        w.setnchannels(1); w.setsampwidth(2); w.setframerate(rate)
        w.writeframes((audio * 32767).astype("<i2").tobytes())
    k = np.arange(int(60 * seconds)) / 60
    o = 0.5 + 0.4 * np.sin(2 * np.pi * 3 * k)
    with open(os.path.join(tmp, "u.csv"), "w") as f:
        f.write("UL_y,LL_y\n" + "".join(f"{5 + 6 * v:.4f},{-5 - 6 * v:.4f}\n" for v in o))
    manifest = {"motion_format": "csv", "motion_rate": 60,
                "layout": {"channels": ["UL_y", "LL_y"], "articulators": [{"name": "MH", "plus": "UL_y", "minus": "LL_y"}]},
                "utterances": [{"id": "u", "audio": "u.wav", "motion": "u.csv"}]}
    with open(os.path.join(tmp, "tiny.json"), "w") as f:
        json.dump(manifest, f)
    subprocess.run([avmap, "-q", "train", "--manifest", os.path.join(tmp, "tiny.json"), "--features", "pp", "--context", "off",
                    "--pca-components", "1", "-N", "2", "-o", os.path.join(tmp, "bundle.npz")], check=True, stdout=subprocess.DEVNULL)
    put("fuzz_npz", "bundle.npz", open(os.path.join(tmp, "bundle.npz"), "rb").read())
put("fuzz_npz", "compressed.npz", npz({"X": npy(rng.normal(size=(5, 2))), "lengths": npy(np.array([2, 3]))}, compressed=True))
for harness in sorted(os.listdir(out)):
    files = os.listdir(os.path.join(out, harness))
    print(harness, len(files), "seeds,", sum(os.path.getsize(os.path.join(out, harness, f)) for f in files), "bytes")
