"""The cross-modal mappers of Fu et al. 2005: R-HMM, LMS-HMM and HMMI.

``Mapper(method="hmmi", n_states=8)`` trains on lists of frame-synchronous
audio and visual sequences (arrays of frames × dimensions) and predicts the
visual trajectory of new audio, with avmap's engine (the CLI's
`train`/`synth` without the front end: the features are the caller's).
"""
import numpy as np

from . import _avmap
from ._checks import choice, count, number, sequences

__all__ = ["Mapper", "load_mapper"]


class Mapper:
    """An audio-to-visual mapper.

    method: "rhmm" (remapping HMM), "lms" (LMS-HMM), "hmmi" (HMM inversion),
    or the trajectory mappers "lms-mlpg" and "hmmi-mlpg" (a joint model on
    [a; v; dv] and the maximum-likelihood trajectory, SPEC 1.5);
    n_states, n_mix, covariance_type ("full" or "diag"), n_iter and tol of its
    Baum-Welch, random_state (the k-means seed), n_threads (0: all cores).
    """

    def __init__(self, method="hmmi", n_states=8, n_mix=1, covariance_type="full", n_iter=100, tol=1e-4, random_state=0,
                 n_threads=0):
        self.method = method
        self.n_states = n_states
        self.n_mix = n_mix
        self.covariance_type = covariance_type
        self.n_iter = n_iter
        self.tol = tol
        self.random_state = random_state
        self.n_threads = n_threads

    def fit(self, audio, visual):
        """Trains on paired sequences (one array each, or lists of equal-length pairs). Returns self."""
        audio, visual = sequences(audio, "audio"), sequences(visual, "visual")
        if len(audio) != len(visual):
            raise ValueError(f"audio has {len(audio)} sequences, visual {len(visual)}")
        for i, (a, v) in enumerate(zip(audio, visual)):
            if len(a) != len(v):
                raise ValueError(f"sequence {i}: {len(a)} audio frames, {len(v)} visual frames (they must be frame-synchronous)")
        frames = sum(len(a) for a in audio)
        states, mix = count(self.n_states, "n_states"), count(self.n_mix, "n_mix")
        if states * mix > frames:
            raise ValueError(f"n_states={states} × n_mix={mix} components for {frames} training frames (at most one per frame)")
        self._mapper, self.history_, self.converged_ = _avmap.train_mapper(
            audio, visual, str(self.method), states, mix, choice(self.covariance_type, "covariance_type", {"full", "diag"}),
            count(self.n_iter, "n_iter", 0), number(self.tol, "tol", 0.0), count(self.random_state or 0, "random_state", 0, 2**64 - 1),
            count(self.n_threads, "n_threads", 0, _avmap.max_threads()))
        return self

    def _check_fitted(self):
        if not hasattr(self, "_mapper"):
            raise ValueError("This Mapper is not fitted yet; call 'fit' or load_mapper")

    def predict(self, audio):
        """The visual trajectory of one audio sequence (an array), or a list of them for a list."""
        self._check_fitted()
        single = isinstance(audio, np.ndarray) and audio.ndim == 2
        out, self.hmmi_iterations_ = self._mapper.synthesize(sequences(audio, "audio", columns=self._mapper.audio_dim),
                                                             count(self.n_threads, "n_threads", 0, _avmap.max_threads()))
        return out[0] if single else out

    @property
    def audio_dim(self):
        self._check_fitted()
        return self._mapper.audio_dim

    @property
    def visual_dim(self):
        self._check_fitted()
        return self._mapper.visual_dim

    def save(self, path):
        """Writes the mapper in avmap's mapper format."""
        self._check_fitted()
        _avmap.save_mapper(str(path), self._mapper)


def load_mapper(path, **kwargs):
    """A Mapper from an avmap mapper file; ``kwargs`` (e.g. n_threads) go to the constructor."""
    mapper = _avmap.load_mapper(str(path))
    m = Mapper(method=mapper.method, **kwargs)
    m._mapper = mapper
    return m
