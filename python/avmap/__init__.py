"""avmap from Python: speech-driven facial animation with cross-modal HMMs.

``avmap.hmm``: Gaussian and Gaussian-mixture HMMs with hmmlearn's API on avmap's engine;
``avmap.Mapper``: the R-HMM, LMS-HMM and HMMI mappers; ``avmap.metrics``: the paper's scores.
"""
from . import hmm, metrics
from .mapper import Mapper, load_mapper

__all__ = ["hmm", "metrics", "Mapper", "load_mapper"]
