"""avmap.hmm against hmmlearn itself: the same data, the same initial parameters, both fitted.

For GaussianHMM with each covariance type, and GMMHMM with each type (with hmmlearn_compat=True,
which reproduces hmmlearn's covariance centring on the old means), prints the largest relative
difference of the fitted parameters and of the log-likelihood traces; the target is 1e-8 for
both. The test suite's version, with many more cases: ctest -R peer_hmmlearn.

Needs hmmlearn (0.3.x) and scikit-learn: the peer in ../shared/peers/hmmlearn-0.3.3 is used when
it is there; exits 77 when they are not importable.
Usage: PYTHONPATH=build/python /usr/bin/python3 bench/python/hmmlearn_parity.py
"""
import os
import sys

import numpy as np

_peer = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "..", "shared", "peers", "hmmlearn-0.3.3")
if os.path.isdir(_peer):
    sys.path.insert(0, _peer)
try:
    from hmmlearn import hmm as reference
except ImportError:
    print("hmmlearn_parity: hmmlearn is not importable (../shared/peers/hmmlearn-0.3.3, with python3-sklearn); nothing compared")
    sys.exit(77)

from avmap import hmm as ours


def relative(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))) if a.size else 0.0


def gaussian(covariance_type, X, lengths, n=4, iterations=8):
    start = ours.GaussianHMM(n_components=n, covariance_type=covariance_type, n_iter=0, random_state=0).fit(X, lengths)
    models = []
    for module in (ours, reference):
        m = module.GaussianHMM(n_components=n, covariance_type=covariance_type, n_iter=iterations, tol=-np.inf, init_params="")
        m.startprob_, m.transmat_, m.means_ = start.startprob_.copy(), start.transmat_.copy(), start.means_.copy()
        m.covars_ = start._covars_.copy()  # the stored form, which both setters take
        m.fit(X, lengths)
        models.append(m)
    a, b = models
    # The stored forms (hmmlearn's covars_ property mangles an (N, d) spherical form into (N·d, d, d)).
    return {"trace": relative(list(a.monitor_.history), list(b.monitor_.history)), "startprob": relative(a.startprob_, b.startprob_),
            "transmat": relative(a.transmat_, b.transmat_), "means": relative(a.means_, b.means_),
            "covars": relative(np.broadcast_to(a._covars_, np.shape(b._covars_)), b._covars_)}


def mixture(covariance_type, X, lengths, n=3, m=2, iterations=8):
    start = ours.GMMHMM(n_components=n, n_mix=m, covariance_type=covariance_type, n_iter=0, random_state=0).fit(X, lengths)
    models = []
    for module, extra in ((ours, {"hmmlearn_compat": True}), (reference, {})):
        g = module.GMMHMM(n_components=n, n_mix=m, covariance_type=covariance_type, n_iter=iterations, tol=-np.inf, init_params="",
                          **extra)
        g.startprob_, g.transmat_, g.weights_ = start.startprob_.copy(), start.transmat_.copy(), start.weights_.copy()
        g.means_, g.covars_ = start.means_.copy(), start.covars_.copy()
        g.fit(X, lengths)
        models.append(g)
    a, b = models
    return {"trace": relative(list(a.monitor_.history), list(b.monitor_.history)), "weights": relative(a.weights_, b.weights_),
            "means": relative(a.means_, b.means_), "covars": relative(a.covars_, b.covars_)}


def main():
    rng = np.random.default_rng(0)
    centres = rng.normal(scale=3.0, size=(6, 5))
    X = centres[rng.integers(0, 6, size=3000 // 20).repeat(20)] + rng.normal(size=(3000, 5))
    lengths = [300] * 10
    worst = 0.0
    for t in ("spherical", "diag", "full", "tied"):
        r = gaussian(t, X, lengths)
        worst = max(worst, max(r.values()))
        print(f"GaussianHMM {t:9s} " + "  ".join(f"{k} {v:.2e}" for k, v in r.items()))
    for t in ("spherical", "diag", "full", "tied"):
        r = mixture(t, X, lengths)
        worst = max(worst, max(r.values()))
        print(f"GMMHMM      {t:9s} " + "  ".join(f"{k} {v:.2e}" for k, v in r.items()) + "  (hmmlearn_compat=True)")
    print(f"largest relative difference {worst:.2e} ({'within' if worst <= 1e-8 else 'BEYOND'} 1e-8)")
    sys.exit(0 if worst <= 1e-8 else 1)


main()
