"""Prediction scores of Fu et al. 2005 (eq. 8), the ones `avmap eval` reports.

Per output dimension: the normalised mean squared error
ε = (1/T) Σ (v̂ − v)² / σ_v² and the correlation coefficient ρ (population
statistics), per sentence, pooled over all frames and as the mean over
sentences. A constant truth or prediction makes ρ NaN.
"""
import numpy as np

from . import _avmap

__all__ = ["score", "evaluate", "mean_filter"]


def score(predicted, truth):
    """{"nmse": (K,), "cc": (K,)} for one (frames × K) prediction and its truth."""
    return _avmap.metrics_score(np.asarray(predicted, dtype=np.float64), np.asarray(truth, dtype=np.float64))


def evaluate(predicted, truth, mean_filter=False):
    """Lists of sentences: {"per_sentence": [...], "pooled": {...}, "sentence_mean": {...}}.

    With ``mean_filter`` the predictions are first smoothed by the paper's
    three-frame moving average (Fig. 4).
    """
    return _avmap.metrics_evaluate([np.asarray(p, dtype=np.float64) for p in predicted],
                                   [np.asarray(t, dtype=np.float64) for t in truth], mean_filter)


def mean_filter(x):
    """v'_t = (v_{t−1} + v_t + v_{t+1}) / 3 over the frames that exist at the edges."""
    return _avmap.mean_filter3(np.asarray(x, dtype=np.float64))
