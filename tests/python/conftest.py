"""Fixtures shared by the package's tests: a tiny corpus and the bundle the CLI trains on it."""
import json
import os
import struct
import subprocess
import wave

import numpy as np
import pytest


def write_wav(path, samples, rate=16000):
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1); w.setsampwidth(2); w.setframerate(rate)
        w.writeframes(struct.pack("<%dh" % len(samples), *samples))


@pytest.fixture(scope="session")
def tiny(tmp_path_factory):
    """A tiny csv-motion corpus and a bundle trained on it by the CLI."""
    binary = os.environ.get("AVMAP_BINARY")
    if not binary:
        pytest.skip("AVMAP_BINARY not set")
    root = tmp_path_factory.mktemp("tiny")
    channels = [f"{s}_{a}" for s in ("UL", "LL", "LC", "RC") for a in "xyz"]
    utterances = []
    for u in range(5):
        t = np.arange(19200) / 16000
        write_wav(root / f"u{u}.wav", (6000 * np.sin(2 * np.pi * (120 + 15 * u) * t) * (0.6 + 0.4 * np.sin(2 * np.pi * t))).astype(int).tolist())
        k = np.arange(72) / 60
        opening = 8 + 4 * np.sin(2 * np.pi * k)
        motion = np.zeros((72, 12))
        motion[:, 2], motion[:, 5], motion[:, 7], motion[:, 10] = opening / 2, -opening / 2, 25 + opening / 4, -25 - opening / 4
        np.savetxt(root / f"u{u}.csv", motion, delimiter=",", header=",".join(channels), comments="")
        utterances.append({"id": f"u{u}", "audio": f"u{u}.wav", "motion": f"u{u}.csv", "speaker": "S1", "split": "train" if u < 4 else "test"})
    layout = {"channels": channels, "articulators": [{"name": "MH", "plus": "UL_z", "minus": "LL_z"}]}
    (root / "tiny.json").write_text(json.dumps({"name": "tiny", "motion_format": "csv", "motion_rate": 60, "layout": layout,
                                                "utterances": utterances}))
    subprocess.run([binary, "-q", "train", "--manifest", str(root / "tiny.json"), "--features", "lpc", "-N", "2", "--method", "lms",
                    "-o", str(root / "model.npz")], check=True, capture_output=True)
    return root
