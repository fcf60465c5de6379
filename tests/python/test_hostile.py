"""Every entry point of the package against bad input (issue 24): NaN and infinity, ragged, empty, complex,
wrong dtype or dimension, absurd sizes and rates. Each is a ValueError or TypeError with avmap's message,
raised at once: never a crash, a silent truncation or a huge allocation."""
import math
import time

import numpy as np
import pytest

import avmap
from avmap import corpus, features, hmm, metrics

RNG = np.random.default_rng(5)
GOOD = RNG.normal(size=(60, 2))


def bad_arrays(good):
    """(name, value, exception) for a 2-D float array like `good`."""
    nan, inf = good.copy(), good.copy()
    nan[3, 1] = np.nan
    inf[2, 0] = np.inf
    return [
        ("NaN", nan, ValueError),
        ("infinity", inf, ValueError),
        ("complex", good.astype(complex) + 1j, TypeError),
        ("strings", np.array([["a", "b"], ["c", "d"]]), TypeError),
        ("ragged", [[1.0, 2.0], [3.0]], ValueError),
        ("empty", np.zeros((0, 2)), ValueError),
        ("one-dimensional", good[:, 0], ValueError),
        ("three-dimensional", good[None], ValueError),
    ]


@pytest.mark.parametrize("name,value,error", bad_arrays(GOOD))
@pytest.mark.parametrize("cls", [hmm.GaussianHMM, hmm.GMMHMM])
def test_hmm_fit_refuses_bad_frames(cls, name, value, error):
    with pytest.raises(error):
        cls(n_components=2, n_iter=2).fit(value)


@pytest.mark.parametrize("name,value,error", bad_arrays(GOOD))
def test_hmm_inference_refuses_bad_frames(name, value, error):
    model = hmm.GaussianHMM(n_components=2, n_iter=2, random_state=0).fit(GOOD)
    for method in (model.score, model.score_samples, model.decode, model.predict, model.predict_proba):
        with pytest.raises(error):
            method(value)


def test_complex_frames_are_not_truncated_to_their_real_part():
    with pytest.raises(TypeError, match="complex values are not supported"):
        hmm.GaussianHMM(n_components=2).fit(GOOD + 0j)


@pytest.mark.parametrize("lengths,message", [([30, -30, 60], "lengths"), ([30.5, 29.5], "whole numbers"), ([10, 10], "doesn't sum to 60 samples"),
                                             ([np.nan, 60], "NaN")])
def test_hmm_refuses_bad_lengths(lengths, message):
    with pytest.raises(ValueError, match=message):
        hmm.GaussianHMM(n_components=2).fit(GOOD, lengths)


@pytest.mark.parametrize("settings,message", [
    (dict(n_components=0), "n_components: 0 is out of range"),
    (dict(n_components=10**9), "n_components=1000000000 × n_mix=1 components for 60 samples"),
    (dict(n_components=2.5), "n_components: expected a whole number"),
    (dict(variance_floor=math.nan), "variance_floor"),
    (dict(variance_floor=-1.0), "variance_floor"),
    (dict(min_covar=math.nan), "min_covar"),
    (dict(posterior_threshold=2.0), "posterior_threshold"),
    (dict(n_threads=10**6), "n_threads"),
    (dict(n_iter=-1), "n_iter"),
    (dict(tol=math.nan), "tol"),
])
def test_hmm_settings_are_checked_before_anything_is_allocated(settings, message):
    start = time.monotonic()
    with pytest.raises((ValueError, TypeError), match=message):
        hmm.GaussianHMM(**{"n_components": 2, **settings}).fit(GOOD)
    assert time.monotonic() - start < 5


@pytest.mark.parametrize("n_mix", [0, 10**9])
def test_gmmhmm_mixtures_are_checked(n_mix):
    with pytest.raises(ValueError, match="n_mix"):
        hmm.GMMHMM(n_components=2, n_mix=n_mix).fit(GOOD)


def paired(n=4, frames=40):
    a = [RNG.normal(size=(frames, 3)) for _ in range(n)]
    return a, [x[:, :2] * 0.5 + RNG.normal(scale=0.1, size=(frames, 2)) for x in a]


def test_mapper_refuses_bad_input():
    audio, visual = paired()
    for name, value, error in bad_arrays(audio[0]):
        with pytest.raises(error):
            avmap.Mapper(n_states=2).fit([value] + audio[1:], visual)
    with pytest.raises(TypeError, match="complex"):
        avmap.Mapper(n_states=2).fit([a + 0j for a in audio], visual)
    with pytest.raises(ValueError, match="sequence 1: 40 audio frames, 39 visual frames"):
        avmap.Mapper(n_states=2).fit(audio, [visual[0], visual[1][:-1]] + visual[2:])
    with pytest.raises(ValueError, match="n_states: 0 is out of range"):
        avmap.Mapper(n_states=0).fit(audio, visual)
    with pytest.raises(ValueError, match="n_mix: 0 is out of range"):
        avmap.Mapper(n_mix=0).fit(audio, visual)
    with pytest.raises(ValueError, match="components for 160 training frames"):
        avmap.Mapper(n_states=10**9).fit(audio, visual)
    with pytest.raises(ValueError, match="n_threads"):
        avmap.Mapper(n_states=2, n_threads=10**6).fit(audio, visual)
    mapper = avmap.Mapper(method="lms", n_states=2, n_iter=3).fit(audio, visual)
    with pytest.raises(ValueError, match="5 columns, expected 3"):
        mapper.predict(np.zeros((10, 5)))
    with pytest.raises(ValueError, match="NaN"):
        mapper.predict(np.full((10, 3), np.nan))


def test_metrics_refuse_bad_input():
    truth = RNG.normal(size=(20, 2))
    with pytest.raises(TypeError, match="complex"):
        metrics.score(truth + 1j, truth)
    with pytest.raises(TypeError, match="complex"):
        metrics.evaluate([truth + 1j], [truth])
    with pytest.raises(ValueError, match="shape"):
        metrics.score(truth[:, :1], truth)
    with pytest.raises(ValueError, match="NaN"):
        metrics.evaluate([np.full((20, 2), np.nan)], [truth])
    with pytest.raises(ValueError, match="2 predicted sentences, 1 true ones"):
        metrics.evaluate([truth, truth], [truth])


def test_front_end_refuses_bad_audio():
    samples = 0.1 * np.sin(np.arange(16000) / 5.0)
    for value, error in [(np.where(np.arange(16000) == 800, np.nan, samples), ValueError), (samples + 1j, TypeError),
                         (np.zeros(0), ValueError), (samples[None], ValueError), (["a"] * 10, TypeError)]:
        with pytest.raises(error):
            features.compute(value, 16000, "mfcc")
    for rate in (1, 0, -16000, math.nan, math.inf, 1e12):
        start = time.monotonic()
        with pytest.raises(ValueError, match="sample_rate"):
            features.compute(samples, rate, "mfcc")
        assert time.monotonic() - start < 2
    with pytest.raises(ValueError, match="unknown feature set"):
        features.compute(samples, 16000, "plp")


def test_transforms_refuse_bad_input():
    data = [RNG.normal(size=(50, 4)) for _ in range(3)]
    nan = [d.copy() for d in data]
    nan[1][4, 2] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        features.pca(nan, 2)
    with pytest.raises(ValueError, match="dims: 0 is out of range"):
        features.pca(data, 0)
    with pytest.raises(ValueError, match="dims: 9 is out of range"):
        features.pca(data, 9)
    with pytest.raises(ValueError, match="NaN"):
        features.lda(nan, data, dims=2, codewords=3)
    with pytest.raises(ValueError, match="codewords"):
        features.lda(data, data, dims=2, codewords=10**9)


def test_a_bundle_refuses_bad_audio_fast(tiny):
    model = avmap.load_model(tiny / "model.npz")
    samples = 0.1 * np.sin(np.arange(16000) / 5.0)
    for rate in (1, 50, math.nan, -1, 1e12):
        start = time.monotonic()
        with pytest.raises(ValueError, match="sample_rate"):
            model.predict_audio(samples, rate)
        assert time.monotonic() - start < 2
    with pytest.raises(ValueError, match="NaN"):
        model.predict_audio(np.where(np.arange(16000) == 5, np.nan, samples), 16000)
    with pytest.raises(TypeError, match="complex"):
        model.predict_audio(samples + 1j, 16000)
    assert model.predict_audio(samples, 16000)["articulators"].shape[1] == 1


def test_corpus_read_names_what_is_wrong(tiny):
    manifest = tiny / "tiny.json"
    with pytest.raises(ValueError, match=r"no split 'valid' in tiny \(splits: train, test\)"):
        corpus.read(manifest=manifest, split="valid")
    with pytest.raises(ValueError, match=r"no speaker 'S2' in tiny \(speakers: S1"):
        corpus.read(manifest=manifest, speakers=["S2"])
    with pytest.raises(TypeError, match="expected a list of strings, got the string 'S1'"):
        corpus.read(manifest=manifest, speakers="S1")
    with pytest.raises(ValueError, match="no utterance 'u9'"):
        corpus.read(manifest=manifest, utterances=["u9"])
    with pytest.raises(ValueError, match="'lda' is fitted on a training split"):
        corpus.read(manifest=manifest, features="lda")
    with pytest.raises(ValueError, match="tolerance"):
        corpus.read(manifest=manifest, tolerance=math.nan)
    frames = corpus.read(manifest=manifest, split="train", features="lpc")
    assert len(frames) == 4 and frames[0]["frame_rate"] == 60
    assert frames[0]["audio"].shape[0] == frames[0]["visual"].shape[0] == frames[0]["articulators"].shape[0]
