"""avmap.hmm against hmmlearn 0.3.3 itself (issue 25): both libraries fitted from the same initial parameters
(or, with hmmlearn_compat, from the same seed) on several sequences of different lengths, over the four
covariance types of both classes, with priors, params and init_params subsets; then decode (viterbi, map),
score_samples, predict_proba, sample with a seed, aic and bic. The target is a relative difference of at most
1e-8 everywhere; the worst figure of every case is printed and written to PARITY_REPORT when that is set.

Run by ctest -R peer_hmmlearn with PYTHONPATH holding the build's package and ../shared/peers/hmmlearn-0.3.3;
skipped (exit 77 through the ctest wrapper) when hmmlearn or scikit-learn is missing.
"""
import json
import logging
import os

import numpy as np
import pytest

hmmlearn = pytest.importorskip("hmmlearn.hmm")
pytest.importorskip("sklearn")

from avmap import hmm as ours  # noqa: E402

reference = hmmlearn
TARGET = 1e-8
WORST = {}


def relative(a, b):
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape, (a.shape, b.shape)
    if a.size == 0:
        return 0.0
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-12)))


def record(case, **figures):
    worst = max(figures.values())
    WORST[case] = worst
    print(f"{case}: worst relative difference {worst:.2e} ({', '.join(f'{k} {v:.1e}' for k, v in figures.items())})")
    assert worst <= TARGET, f"{case}: {figures}"


@pytest.fixture(scope="module", autouse=True)
def report():
    yield
    path = os.environ.get("PARITY_REPORT")
    if path:
        with open(path, "w") as f:
            json.dump(WORST, f, indent=1, sort_keys=True)


def data(d=3, seed=0):
    rng = np.random.default_rng(seed)
    centres = rng.normal(scale=3.0, size=(5, d))
    lengths = [120, 75, 200, 31, 94]  # sequences of different lengths
    states = rng.integers(0, 5, size=sum(lengths) // 15 + 1).repeat(15)[: sum(lengths)]
    return centres[states] + rng.normal(size=(sum(lengths), d)), lengths


X, LENGTHS = data()
N, M = 4, 2


def initial_gaussian(covariance_type, seed=1):
    rng = np.random.RandomState(seed)
    d = X.shape[1]
    start = rng.dirichlet(np.ones(N))
    trans = rng.dirichlet(np.ones(N) * 3, size=N)
    means = X[rng.choice(len(X), N, replace=False)]
    a = rng.normal(size=(N, d, d)) * 0.3
    full = a @ a.transpose(0, 2, 1) + np.eye(d)
    covars = {"full": full, "diag": np.array([np.diag(c) for c in full]), "spherical": np.array([np.trace(c) / d for c in full]),
              "tied": full[0]}[covariance_type]
    return start, trans, means, covars


def gaussian_pair(covariance_type, **settings):
    start, trans, means, covars = initial_gaussian(covariance_type)
    models = []
    for module in (ours, reference):
        m = module.GaussianHMM(n_components=N, covariance_type=covariance_type, init_params="", tol=-np.inf, **settings)
        m.startprob_, m.transmat_, m.means_, m.covars_ = start.copy(), trans.copy(), means.copy(), covars.copy()
        models.append(m)
    return models


def compare_gaussian(a, b):
    return dict(trace=relative(list(a.monitor_.history), list(b.monitor_.history)), startprob=relative(a.startprob_, b.startprob_),
                transmat=relative(a.transmat_, b.transmat_), means=relative(a.means_, b.means_),
                covars=relative(np.broadcast_to(a._covars_, np.shape(b._covars_)), b._covars_))


@pytest.mark.parametrize("covariance_type", ["spherical", "diag", "full", "tied"])
def test_gaussian_fit(covariance_type):
    a, b = gaussian_pair(covariance_type, n_iter=12)
    a.fit(X, LENGTHS)
    b.fit(X, LENGTHS)
    record(f"GaussianHMM {covariance_type} fit", **compare_gaussian(a, b))


@pytest.mark.parametrize("covariance_type", ["spherical", "diag", "full", "tied"])
def test_gaussian_priors(covariance_type):
    d = X.shape[1]
    priors = dict(startprob_prior=2.0, transmat_prior=np.full((N, N), 1.5), means_prior=np.full((N, d), 0.5), means_weight=3.0,
                  covars_prior=0.4 if covariance_type in ("spherical", "diag") else 0.4 * np.eye(d), covars_weight=6.0)
    a, b = gaussian_pair(covariance_type, n_iter=8, **priors)
    a.fit(X, LENGTHS)
    b.fit(X, LENGTHS)
    record(f"GaussianHMM {covariance_type} priors", **compare_gaussian(a, b))


@pytest.mark.parametrize("params", ["st", "mc", "m", "stm"])  # (hmmlearn's own update needs 'm' with 'c')
def test_gaussian_params_subsets(params):
    a, b = gaussian_pair("full", n_iter=6, params=params)
    a.fit(X, LENGTHS)
    b.fit(X, LENGTHS)
    record(f"GaussianHMM full params={params}", **compare_gaussian(a, b))


@pytest.mark.parametrize("init_params", ["st", "c", "stc"])
def test_gaussian_init_params_subsets(init_params):
    # The parameters not in init_params are given; those in it are initialised from random_state: startprob_ and
    # transmat_ from the same Dirichlet draws as hmmlearn's, the covariances from the data.
    start, trans, means, covars = initial_gaussian("diag")
    models = []
    for module in (ours, reference):
        m = module.GaussianHMM(n_components=N, covariance_type="diag", init_params=init_params, n_iter=6, tol=-np.inf, random_state=7)
        m.startprob_, m.transmat_, m.means_, m.covars_ = start.copy(), trans.copy(), means.copy(), covars.copy()
        m.fit(X, LENGTHS)
        models.append(m)
    record(f"GaussianHMM diag init_params={init_params}", **compare_gaussian(*models))


@pytest.mark.parametrize("covariance_type", ["spherical", "diag", "full", "tied"])
def test_gaussian_from_the_same_seed_with_hmmlearn_compat(covariance_type):
    # Everything initialised by both (scikit-learn's KMeans for the means): the same initial model, the same fit.
    a = ours.GaussianHMM(n_components=N, covariance_type=covariance_type, n_iter=8, tol=-np.inf, random_state=3, hmmlearn_compat=True)
    b = reference.GaussianHMM(n_components=N, covariance_type=covariance_type, n_iter=8, tol=-np.inf, random_state=3)
    a.fit(X, LENGTHS)
    b.fit(X, LENGTHS)
    record(f"GaussianHMM {covariance_type} same seed (hmmlearn_compat)", **compare_gaussian(a, b))


def test_gaussian_inference():
    a, b = gaussian_pair("full", n_iter=5)
    a.fit(X, LENGTHS)
    b.fit(X, LENGTHS)
    figures = {}
    for algorithm in ("viterbi", "map"):
        la, sa = a.decode(X, LENGTHS, algorithm=algorithm)
        lb, sb = b.decode(X, LENGTHS, algorithm=algorithm)
        assert np.array_equal(sa, sb), algorithm
        figures[f"decode {algorithm}"] = relative(la, lb)
    la, pa = a.score_samples(X, LENGTHS)
    lb, pb = b.score_samples(X, LENGTHS)
    figures["score_samples"] = max(relative(la, lb), float(np.max(np.abs(pa - pb))))
    figures["predict_proba"] = float(np.max(np.abs(a.predict_proba(X, LENGTHS) - b.predict_proba(X, LENGTHS))))
    figures["score"] = relative(a.score(X, LENGTHS), b.score(X, LENGTHS))
    figures["aic"] = relative(a.aic(X, LENGTHS), b.aic(X, LENGTHS))
    figures["bic"] = relative(a.bic(X, LENGTHS), b.bic(X, LENGTHS))
    assert np.array_equal(a.predict(X, LENGTHS), b.predict(X, LENGTHS))
    xa, za = a.sample(300, random_state=11)
    xb, zb = b.sample(300, random_state=11)
    assert np.array_equal(za, zb)
    figures["sample"] = relative(xa, xb)
    figures["stationary"] = relative(a.get_stationary_distribution(), b.get_stationary_distribution())
    record("GaussianHMM full inference", **figures)


def mixture_data(d=3, seed=4):
    """A chain of N states, each emitting from two well-separated clusters of its own: a mixture model that EM can
    fit without collapsing a component (where a component does collapse, both libraries leave the well-posed
    regime and their traces part at rounding level, amplified)."""
    rng = np.random.default_rng(seed)
    centres = rng.normal(scale=6.0, size=(N, M, d))
    states = rng.integers(0, N, size=sum(LENGTHS) // 12 + 1).repeat(12)[: sum(LENGTHS)]
    mixes = rng.integers(0, M, size=sum(LENGTHS))
    return centres[states, mixes] + rng.normal(size=(sum(LENGTHS), d)), centres


XM, CENTRES = mixture_data()


def initial_mixture(covariance_type, seed=2):
    rng = np.random.RandomState(seed)
    d = XM.shape[1]
    start = rng.dirichlet(np.ones(N))
    trans = rng.dirichlet(np.ones(N) * 3, size=N)
    weights = rng.dirichlet(np.ones(M) * 2, size=N)
    means = CENTRES + rng.normal(scale=0.5, size=CENTRES.shape)  # near the clusters: a start EM need not rescue
    a = rng.normal(size=(N, M, d, d)) * 0.3
    full = a @ np.swapaxes(a, 2, 3) + np.eye(d)
    covars = {"full": full, "diag": np.einsum("nmii->nmi", full), "spherical": np.einsum("nmii->nm", full) / d, "tied": full[:, 0]}[covariance_type]
    return start, trans, weights, means, covars


def mixture_pair(covariance_type, **settings):
    start, trans, weights, means, covars = initial_mixture(covariance_type)
    models = []
    for module, extra in ((ours, {"hmmlearn_compat": True}), (reference, {})):
        g = module.GMMHMM(n_components=N, n_mix=M, covariance_type=covariance_type, init_params="", tol=-np.inf, **settings, **extra)
        g.startprob_, g.transmat_, g.weights_, g.means_, g.covars_ = start.copy(), trans.copy(), weights.copy(), means.copy(), covars.copy()
        models.append(g)
    return models


def compare_mixture(a, b):
    return dict(trace=relative(list(a.monitor_.history), list(b.monitor_.history)), startprob=relative(a.startprob_, b.startprob_),
                transmat=relative(a.transmat_, b.transmat_), weights=relative(a.weights_, b.weights_), means=relative(a.means_, b.means_),
                covars=relative(a.covars_, b.covars_))


@pytest.mark.parametrize("covariance_type", ["spherical", "diag", "full", "tied"])
def test_mixture_fit_hmmlearn_compat(covariance_type):
    a, b = mixture_pair(covariance_type, n_iter=10)
    a.fit(XM, LENGTHS)
    b.fit(XM, LENGTHS)
    record(f"GMMHMM {covariance_type} fit (hmmlearn_compat)", **compare_mixture(a, b))


@pytest.mark.parametrize("covariance_type", ["diag", "full"])
def test_mixture_priors_hmmlearn_compat(covariance_type):
    d = XM.shape[1]
    priors = dict(weights_prior=2.0, means_prior=0.3, means_weight=2.0,
                  covars_prior=0.5 if covariance_type == "diag" else np.broadcast_to(0.5 * np.eye(d), (N, M, d, d)).copy(),
                  covars_weight=1.0 if covariance_type == "diag" else 2.0)
    a, b = mixture_pair(covariance_type, n_iter=6, **priors)
    a.fit(XM, LENGTHS)
    b.fit(XM, LENGTHS)
    record(f"GMMHMM {covariance_type} priors (hmmlearn_compat)", **compare_mixture(a, b))


@pytest.mark.parametrize("params", ["stw", "mc", "w"])
def test_mixture_params_subsets(params):
    a, b = mixture_pair("diag", n_iter=5, params=params)
    a.fit(XM, LENGTHS)
    b.fit(XM, LENGTHS)
    record(f"GMMHMM diag params={params} (hmmlearn_compat)", **compare_mixture(a, b))


@pytest.mark.parametrize("covariance_type", ["diag", "full"])
def test_mixture_from_the_same_seed_with_hmmlearn_compat(covariance_type):
    a = ours.GMMHMM(n_components=3, n_mix=2, covariance_type=covariance_type, n_iter=6, tol=-np.inf, random_state=5, hmmlearn_compat=True)
    b = reference.GMMHMM(n_components=3, n_mix=2, covariance_type=covariance_type, n_iter=6, tol=-np.inf, random_state=5)
    a.fit(XM, LENGTHS)
    b.fit(XM, LENGTHS)
    record(f"GMMHMM {covariance_type} same seed (hmmlearn_compat)", **compare_mixture(a, b))


def test_mixture_inference():
    a, b = mixture_pair("full", n_iter=4)
    a.fit(XM, LENGTHS)
    b.fit(XM, LENGTHS)
    figures = {}
    for algorithm in ("viterbi", "map"):
        la, sa = a.decode(X, LENGTHS, algorithm=algorithm)
        lb, sb = b.decode(X, LENGTHS, algorithm=algorithm)
        assert np.array_equal(sa, sb), algorithm
        figures[f"decode {algorithm}"] = relative(la, lb)
    la, pa = a.score_samples(XM, LENGTHS)
    lb, pb = b.score_samples(XM, LENGTHS)
    figures["score_samples"] = max(relative(la, lb), float(np.max(np.abs(pa - pb))))
    figures["aic"] = relative(a.aic(XM, LENGTHS), b.aic(XM, LENGTHS))
    figures["bic"] = relative(a.bic(XM, LENGTHS), b.bic(XM, LENGTHS))
    xa, za = a.sample(200, random_state=13)
    xb, zb = b.sample(200, random_state=13)
    assert np.array_equal(za, zb)
    figures["sample"] = relative(xa, xb)
    record("GMMHMM full inference (hmmlearn_compat)", **figures)


def test_mixture_default_is_the_ml_update():
    # Without hmmlearn_compat avmap centres on the updated means; the difference from hmmlearn is ΔμΔμᵀ and so
    # vanishes as EM converges. What is compared: avmap's default never lowers the likelihood (EM).
    start, trans, weights, means, covars = initial_mixture("full")
    g = ours.GMMHMM(n_components=N, n_mix=M, covariance_type="full", init_params="", n_iter=15, tol=-np.inf)
    g.startprob_, g.transmat_, g.weights_, g.means_, g.covars_ = start, trans, weights, means, covars
    g.fit(XM, LENGTHS)
    history = np.array(g.monitor_.history)
    assert np.all(np.diff(history) >= -1e-8 * np.abs(history[:-1]))


def capture(caplog, action):
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="hmmlearn.base"):
        action()
    return [r.getMessage() for r in caplog.records]


def test_the_warnings_are_hmmlearns(caplog):
    start, trans, means, covars = initial_gaussian("diag")
    messages = []
    for module in (ours, reference):
        m = module.GaussianHMM(n_components=N, covariance_type="diag", n_iter=1, random_state=0)
        m.startprob_ = start.copy()
        m.means_ = means.copy()
        messages.append(capture(caplog, lambda: m.fit(X[:40], [40])))
    assert messages[0] == messages[1] and any("will be overwritten during initialization because 'init_params' contains 's'" in x
                                              for x in messages[0])
    few = []
    for module in (ours, reference):
        m = module.GaussianHMM(n_components=4, covariance_type="full", n_iter=1, random_state=0, init_params="stc")
        m.means_ = means.copy()
        few.append(capture(caplog, lambda: m.fit(X[:6])))
    assert few[0] == few[1] and any("degenerate solution" in x for x in few[0])


def test_covariance_inputs_hmmlearn_accepts():
    d = X.shape[1]
    for value in (np.full(N, 1.5), np.full((N, d), 1.5)):  # spherical: (N,) or (N, d) with constant rows
        for module in (ours, reference):
            m = module.GaussianHMM(n_components=N, covariance_type="spherical")
            m.covars_ = value
    for bad in (np.full(N - 1, 1.0), np.full(N, -1.0)):
        for module in (ours, reference):
            with pytest.raises(ValueError):
                module.GaussianHMM(n_components=N, covariance_type="spherical").covars_ = bad


def test_zero_variance_feature_fits_like_hmmlearn():
    # A feature that is constant: min_covar in the initialisation and the covariance prior keep the fit going.
    Z = X.copy()
    Z[:, 1] = 3.0
    for covariance_type in ("full", "diag", "tied", "spherical"):
        a = ours.GaussianHMM(n_components=3, covariance_type=covariance_type, n_iter=5, random_state=0, hmmlearn_compat=True).fit(Z, LENGTHS)
        b = reference.GaussianHMM(n_components=3, covariance_type=covariance_type, n_iter=5, random_state=0).fit(Z, LENGTHS)
        record(f"GaussianHMM {covariance_type} zero-variance feature (hmmlearn_compat)", **compare_gaussian(a, b))


def test_mixture_one_sequence_against_five_is_hmmleans_with_compat():
    # The case: GMMHMM fitted on 1,000 frames as one sequence and as 5 × 200 with init_params="mcw". With
    # hmmlearn_compat (scikit-learn's KMeans, the old-mean centring) avmap is hmmlearn to rounding, whatever the
    # split; without it avmap's own k-means++ starts elsewhere (the whole cause of the difference hmmlearn shows).
    rng = np.random.RandomState(0)
    g = reference.GMMHMM(n_components=3, n_mix=2, covariance_type="diag", init_params="")
    g.startprob_ = np.array([0.2, 0.3, 0.5])
    g.transmat_ = np.array([[0.6, 0.2, 0.2], [0.2, 0.6, 0.2], [0.2, 0.2, 0.6]])
    g.weights_ = np.array([[0.4, 0.6], [0.5, 0.5], [0.3, 0.7]])
    g.means_, g.covars_ = rng.normal(scale=4, size=(3, 2, 2)), np.full((3, 2, 2), 0.5)
    Y, _ = g.sample(1000, random_state=1)
    figures = {}
    for lengths in (None, [200] * 5):
        fitted = []
        for module, extra in ((ours, {"hmmlearn_compat": True}), (reference, {})):
            m = module.GMMHMM(n_components=3, n_mix=2, covariance_type="diag", random_state=2, n_iter=20, init_params="mcw", **extra)
            m.startprob_, m.transmat_ = g.startprob_.copy(), g.transmat_.copy()
            fitted.append(m.fit(Y, lengths))
        figures[f"lengths {'one' if lengths is None else '5x200'}"] = max(compare_mixture(*fitted).values())
    record("GMMHMM diag one sequence and 5 x 200, init mcw (hmmlearn_compat)", **figures)
