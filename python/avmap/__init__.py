"""avmap from Python: speech-driven facial animation with cross-modal HMMs.

``avmap.hmm``: Gaussian and Gaussian-mixture HMMs with hmmlearn's API on avmap's engine;
``avmap.Mapper``: the R-HMM, LMS-HMM and HMMI mappers on your own features;
``avmap.load_model``: a bundle written by ``avmap train`` (front end, transforms, mapper);
``avmap.features``: the paper's audio front end; ``avmap.metrics``: its scores;
``avmap.corpus``: manifests and STEM-E2VA folders into arrays.
"""
from . import corpus, features, hmm, metrics
from . import _avmap
from ._avmap import __version__
from ._checks import number, real_array
from .mapper import Mapper, load_mapper

__all__ = ["hmm", "metrics", "features", "corpus", "Mapper", "load_mapper", "load_model", "AvModel", "__version__"]


class AvModel:
    """A bundle of ``avmap train`` (front end, transforms, mapper). ``predict_wav(path)`` and
    ``predict_audio(samples, sample_rate)`` return a dict of the predicted PCA components, marker positions
    and articulators (frames × …), their names and the frame rate; the bundle's settings are its attributes
    (``features``, ``method``, ``front_end``, ``trained_on``, …)."""

    def __init__(self, bundle):
        self._bundle = bundle

    def __getattr__(self, name):
        return getattr(self._bundle, name)

    def predict_wav(self, path):
        return self._bundle.predict_wav(str(path))

    def predict_audio(self, samples, sample_rate):
        """Mono samples (full scale ±1) at ``sample_rate`` Hz (100 Hz … 1 MHz), resampled to the model's rate."""
        return self._bundle.predict_audio(real_array(samples, "samples", ndim=1), number(sample_rate, "sample_rate", 100.0, 1e6))

    def adapt(self, wavs, method="cmllr", form="diagonal", prior=10.0, seconds=0.0, iterations=20, tol=1e-6, threads=0,
              warps=(0.80, 1.20, 0.02), classes=1):
        """A copy adapted to the voice of these recordings, from their audio alone (``avmap adapt``):
        ``method`` "cmllr" | "map" | "cmllr+map" | "mllr" | "mllr+var", each optionally after VTLN ("vtln+cmllr", …, or "vtln"
        alone; its grid ``warps`` = (low, high, step)), CMLLR's regression ``classes`` and ``form`` "full" | "block" | "diagonal" | "bias", MAP's
        ``prior`` τ (frames), at most ``seconds`` of audio (0: all). ``adaptation`` describes the result (with
        ``audio_means`` for the mean-adapting methods, MLLR's ``mean_transform`` [A b], and VTLN's ``warp`` with its
        grid's ``warps`` and ``warp_log_likelihoods``)."""
        if isinstance(wavs, (str, bytes)) or hasattr(wavs, "__fspath__"):
            wavs = [wavs]
        return AvModel(self._bundle.adapted([str(w) for w in wavs], str(method), str(form), number(prior, "prior", 0.0, 1e12),
                                            number(seconds, "seconds", 0.0, 1e9), int(iterations), number(tol, "tol", 0.0, 1.0),
                                            int(threads), [number(w, "warps", 0.0, 10.0) for w in warps], int(classes)))

    def save(self, path):
        """Writes the bundle (``avmap-av-model`` .npz), its adaptation included."""
        self._bundle.save(str(path))


def load_model(path):
    """The audio-visual bundle of ``avmap train`` (an :class:`AvModel`)."""
    return AvModel(_avmap.load_av_model(str(path)))
