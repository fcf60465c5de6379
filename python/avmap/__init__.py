"""avmap from Python: speech-driven facial animation with cross-modal HMMs.

``avmap.hmm``: Gaussian HMMs with hmmlearn's API on avmap's engine.
"""
from . import hmm

__all__ = ["hmm"]
