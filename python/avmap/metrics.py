"""Prediction scores of Fu et al. 2005 (eq. 8), the ones `avmap eval` reports.

Per output dimension: the normalised mean squared error
ε = (1/T) Σ (v̂ − v)² / σ_v² and the correlation coefficient ρ (population
statistics), per sentence, pooled over all frames and as the mean over
sentences. A constant truth or prediction makes ρ NaN.
"""

from . import _avmap
from ._checks import real_array, sequences

__all__ = ["score", "evaluate", "mean_filter"]


def score(predicted, truth):
    """{"nmse": (K,), "cc": (K,)} for one (frames × K) prediction and its truth."""
    predicted, truth = real_array(predicted, "predicted", ndim=2), real_array(truth, "truth", ndim=2)
    if predicted.shape != truth.shape:
        raise ValueError(f"predicted has shape {predicted.shape}, truth {truth.shape}")
    return _avmap.metrics_score(predicted, truth)


def evaluate(predicted, truth, mean_filter=False):
    """Lists of sentences: {"per_sentence": [...], "pooled": {...}, "sentence_mean": {...}}.

    With ``mean_filter`` the predictions are first smoothed by the paper's
    three-frame moving average (Fig. 4).
    """
    predicted, truth = sequences(predicted, "predicted"), sequences(truth, "truth")
    if len(predicted) != len(truth):
        raise ValueError(f"{len(predicted)} predicted sentences, {len(truth)} true ones")
    for i, (p, t) in enumerate(zip(predicted, truth)):
        if p.shape != t.shape:
            raise ValueError(f"sentence {i}: predicted has shape {p.shape}, truth {t.shape}")
    return _avmap.metrics_evaluate(predicted, truth, bool(mean_filter))


def mean_filter(x):
    """v'_t = (v_{t−1} + v_t + v_{t+1}) / 3 over the frames that exist at the edges."""
    return _avmap.mean_filter3(real_array(x, "x", ndim=2))
