"""The paper's audio front end from Python: PP, LPC, LSF, MFCC, PCBF and COMB.

``compute(samples, sample_rate, "mfcc")`` gives the frames × dimensions
matrix the CLI's front end computes (resampled to the front end's analysis
rate, framed at its visual frame rate, with the ±5-frame tapped-delay
context unless ``context=False``). ``front_end`` is a dict of the front-end
settings (as a bundle records them; ``default_front_end()`` lists them).
``lda(audio, visual)`` fits the paper's LDA of (COMB) audio features with the k-means codewords of the
visual vectors as classes; ``pca(visual, dims)`` the visual PCA. Both return objects with ``apply`` /
``project`` and ``back_project``, as the bundles of ``avmap train`` use them.
"""
import json


from . import _avmap
from ._checks import count, real_array, sequences

__all__ = ["compute", "from_wav", "default_front_end", "SETS", "lda", "pca"]

SETS = ("pp", "lpc", "lsf", "mfcc", "pcbf", "comb")


def default_front_end():
    """The front-end settings avmap uses unless told otherwise (a dict)."""
    return json.loads(_avmap.default_front_end())


def compute(samples, sample_rate, feature_set="mfcc", context=True, front_end=None):
    """One feature set of a mono recording (float samples, full scale ±1, at 100 Hz … 1 MHz)."""
    samples = real_array(samples, "samples", ndim=1)
    rate = _sample_rate(sample_rate)
    if front_end is not None and not isinstance(front_end, dict):
        raise TypeError(f"front_end: expected a dict of settings (default_front_end()), got {type(front_end).__name__}")
    return _avmap.audio_features(samples, rate, str(feature_set), bool(context), "" if front_end is None else json.dumps(front_end))


def _sample_rate(rate):
    from ._checks import number
    return number(rate, "sample_rate", 100.0, 1e6)


def from_wav(path, feature_set="mfcc", context=True, front_end=None):
    """``compute`` on an audio file (WAV, FLAC, … through libsndfile)."""
    samples, rate = _avmap.read_wav(str(path))
    return compute(samples, rate, feature_set, context, front_end)


def lda(audio, visual, dims=10, codewords=32, seed=0):
    """The LDA of audio frames whose classes are the k-means codewords of the paired visual frames.

    audio, visual: lists of frame-synchronous (frames × dims) arrays. Returns an object with
    ``apply(x)`` ((x − mean) W, ``dims`` columns) and ``eigenvalues``.
    """
    audio, visual = sequences(audio, "audio"), sequences(visual, "visual")
    return _avmap.LinearDiscriminant.fit_to_visual(audio, visual, count(dims, "dims", 1, audio[0].shape[1]),
                                                   count(codewords, "codewords", 2, 1 << 20), count(seed, "seed", 0, 2**64 - 1))


def pca(training, dims):
    """PCA of a list of (frames × channels) arrays: ``project``, ``back_project``, ``variances``, ``explained``."""
    training = sequences(training, "training")
    return _avmap.PrincipalComponents.fit(training, count(dims, "dims", 1, training[0].shape[1]))
