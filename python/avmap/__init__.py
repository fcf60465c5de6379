"""avmap from Python: speech-driven facial animation with cross-modal HMMs.

``avmap.hmm``: Gaussian and Gaussian-mixture HMMs with hmmlearn's API on avmap's engine;
``avmap.Mapper``: the R-HMM, LMS-HMM and HMMI mappers on your own features;
``avmap.load_model``: a bundle written by ``avmap train`` (front end, transforms, mapper);
``avmap.features``: the paper's audio front end; ``avmap.metrics``: its scores;
``avmap.corpus``: manifests and STEM-E2VA folders into arrays.
"""
from . import corpus, features, hmm, metrics
from . import _avmap
from .mapper import Mapper, load_mapper

__all__ = ["hmm", "metrics", "features", "corpus", "Mapper", "load_mapper", "load_model"]


def load_model(path):
    """The audio-visual bundle of ``avmap train``: ``predict_wav(path)`` and ``predict_audio(samples, rate)``
    return a dict of the predicted PCA components, marker positions and articulators (frames × …), their
    names and the frame rate."""
    return _avmap.load_av_model(str(path))
