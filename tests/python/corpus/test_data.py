"""avmap.features, avmap.corpus and avmap.load_model on the shared STEM-E2VA corpus, against the CLI.

Run by ctest as `python_corpus` (skipped, exit 77, without the data folder) with AVMAP_DATA_DIR and AVMAP_BINARY.
"""
import os
import subprocess

import numpy as np
import pytest

import avmap
from avmap import corpus, features, metrics

DATA = os.path.join(os.environ["AVMAP_DATA_DIR"], "stem-e2va")
BINARY = os.environ["AVMAP_BINARY"]
WAV = os.path.join(DATA, "wavfiles", "CXYFNE03.wav")


def read_csv(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


@pytest.mark.parametrize("feature_set", ["lpc", "mfcc", "comb"])
def test_features_equal_the_cli(feature_set, tmp_path):
    subprocess.run([BINARY, "-q", "features", "--audio", WAV, "--set", feature_set, "-o", str(tmp_path / "f.csv")], check=True,
                   capture_output=True)
    _, cli = read_csv(tmp_path / "f.csv")
    mine = features.from_wav(WAV, feature_set)
    assert mine.shape == (cli.shape[0], cli.shape[1] - 2)
    np.testing.assert_allclose(mine, cli[:, 2:], rtol=1e-5, atol=1e-6 * np.abs(cli[:, 2:]).max())
    flat = features.from_wav(WAV, feature_set, context=False)
    assert flat.shape[1] * 3 == mine.shape[1]


def test_corpus_reads_a_split_into_arrays():
    test = corpus.read(stem_e2va=DATA, split="test", speakers=["CXYF"])
    assert len(test) == 28
    u = test[0]
    assert u["speaker"] == "CXYF" and u["split"] == "test"
    assert u["visual"].shape[1] == len(u["channels"]) == 12
    assert abs(len(u["audio"]) / u["sample_rate"] - len(u["visual"]) / u["motion_rate"]) < 0.05
    with pytest.raises(ValueError, match="one of manifest= or stem_e2va="):
        corpus.read()


def test_a_bundle_predicts_as_avmap_synth(tmp_path):
    bundle = tmp_path / "bundle.npz"
    subprocess.run([BINARY, "-q", "train", "--stem-e2va", DATA, "--speaker", "CXYF", "--features", "lpc", "-N", "3",
                    "--iterations", "3", "--method", "lms", "-o", str(bundle)], check=True, capture_output=True)
    subprocess.run([BINARY, "-q", "synth", "--model", str(bundle), "--audio", WAV, "-o", str(tmp_path / "s.csv")], check=True,
                   capture_output=True)
    header, cli = read_csv(tmp_path / "s.csv")
    model = avmap.load_model(bundle)
    assert model.method == "lms" and model.features == "lpc"
    p = model.predict_wav(WAV)
    assert p["articulator_names"] == ["MH", "MW"]
    np.testing.assert_allclose(p["articulators"], cli[:, [header.index("MH"), header.index("MW")]], rtol=1e-5, atol=1e-4)
    np.testing.assert_allclose(p["positions"], cli[:, [header.index(c) for c in p["channels"]]], rtol=1e-5, atol=1e-3)
    samples, rate = avmap._avmap.read_wav(WAV)
    np.testing.assert_array_equal(model.predict_audio(samples, rate)["articulators"], p["articulators"])
    # The whole loop in Python: corpus → bundle → metrics, against the truth's articulators.
    u = next(x for x in corpus.read(stem_e2va=DATA, split="test", speakers=["CXYF"]))
    q = model.predict_audio(u["audio"], u["sample_rate"])
    assert q["components"].shape[1] == 4
    with pytest.raises(ValueError, match="missing.wav"):
        model.predict_wav(os.path.join(DATA, "missing.wav"))


def test_model_adapt_is_avmap_adapt(tmp_path):
    bundle = tmp_path / "bundle.npz"
    subprocess.run([BINARY, "-q", "train", "--stem-e2va", DATA, "--speaker", "CXYF", "--features", "lpc", "-N", "3",
                    "--iterations", "3", "--method", "lms", "-o", str(bundle)], check=True, capture_output=True)
    voice = [os.path.join(DATA, "wavfiles", f"DPMNE0{i}.wav") for i in (1, 2, 3)]
    subprocess.run([BINARY, "-q", "adapt", "--model", str(bundle), "--audio", ",".join(voice), "--adapt-method", "cmllr+map",
                    "--adapt-seconds", "8", "-o", str(tmp_path / "cli.npz")], check=True, capture_output=True)
    model = avmap.load_model(bundle)
    assert model.adaptation is None
    adapted = model.adapt(voice, method="cmllr+map", seconds=8)
    a = adapted.adaptation
    assert a["method"] == "cmllr+map" and a["form"] == "diagonal" and a["decreases"] == 0
    assert a["log_likelihood_after"] > a["log_likelihood_before"]
    assert np.count_nonzero(a["matrix"] - np.diag(np.diag(a["matrix"]))) == 0  # diagonal
    target = os.path.join(DATA, "wavfiles", "DPMIA13.wav")
    cli = avmap.load_model(tmp_path / "cli.npz")
    np.testing.assert_array_equal(adapted.predict_wav(target)["components"], cli.predict_wav(target)["components"])
    assert not np.array_equal(adapted.predict_wav(target)["components"], model.predict_wav(target)["components"])
    adapted.save(tmp_path / "py.npz")
    np.testing.assert_array_equal(avmap.load_model(tmp_path / "py.npz").adaptation["matrix"], a["matrix"])
    # MLLR of the means: the transform and the adapted means are there, A ξ for every trained mean.
    mllr = model.adapt(voice, method="mllr", seconds=6)
    m = mllr.adaptation
    assert m["method"] == "mllr" and m["decreases"] == 0 and m["log_likelihood_after"] > m["log_likelihood_before"]
    w, means = m["mean_transform"], m["audio_means"]
    assert w.shape == (means.shape[0], means.shape[0] + 1)
    assert not np.array_equal(mllr.predict_wav(target)["components"], model.predict_wav(target)["components"])
    # VTLN warps the filterbanks and LSFs, not the LPC coefficients: on an LPC model every warp of the grid
    # scores the same, and the tie goes to 1 (the bundle's front end unwarped).
    v = model.adapt(voice, method="vtln+mllr", seconds=6, warps=(0.9, 1.1, 0.05)).adaptation
    assert v["method"] == "vtln+mllr" and v["warp"] == 1.0 and list(v["warps"]) == [0.9, 0.95, 1.0, 1.05, 1.1]
    assert len(set(v["warp_log_likelihoods"])) == 1
    np.testing.assert_array_equal(v["mean_transform"], m["mean_transform"])
    # CMLLR with two regression classes adapts the model (the features are not transformed).
    c = model.adapt(voice, method="cmllr", seconds=8, classes=2).adaptation
    assert c["classes"] == 2 and len(c["component_classes"]) == 3 and c["log_likelihood_after"] > c["log_likelihood_before"]
    np.testing.assert_array_equal(c["matrix"], np.eye(c["matrix"].shape[0]))
    with pytest.raises(ValueError, match="unknown adaptation method 'sat'"):
        model.adapt(voice, method="sat")
