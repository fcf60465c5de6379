"""avmap.hmm.GaussianHMM: hmmlearn's API and semantics on textbook cases, and agreement with the CLI.

Run by ctest (`ctest -R python`) with PYTHONPATH=build/python and AVMAP_BINARY=build/apps/avmap.
"""
import itertools
import json
import os
import subprocess

import numpy as np
import pytest

from avmap import hmm

TYPES = ["spherical", "diag", "full", "tied"]


def gaussian_logpdf(x, mean, cov):
    d = len(mean)
    diff = x - mean
    _, logdet = np.linalg.slogdet(cov)
    return -0.5 * (d * np.log(2 * np.pi) + logdet + diff @ np.linalg.solve(cov, diff))


def tiny_model(covariance_type, seed=0):
    """Two states in two dimensions with every parameter set (no initialisation)."""
    rng = np.random.RandomState(seed)
    m = hmm.GaussianHMM(n_components=2, covariance_type=covariance_type, init_params="")
    m.startprob_ = np.array([0.6, 0.4])
    m.transmat_ = np.array([[0.7, 0.3], [0.2, 0.8]])
    m.means_ = np.array([[0.0, 1.0], [2.0, -1.0]])
    a = rng.normal(size=(2, 2, 2)) * 0.3
    full = np.array([x @ x.T + np.eye(2) for x in a])
    m.covars_ = {"spherical": np.array([0.8, 1.5]), "diag": np.array([[0.8, 1.2], [1.5, 0.6]]),
                 "full": full, "tied": full[0]}[covariance_type]
    return m


def brute_force(m, X):
    """Sum and maximum over every state path: log p(X), posteriors, best path."""
    n, T = m.n_components, len(X)
    covars = m.covars_
    logb = np.array([[gaussian_logpdf(x, m.means_[j], covars[j]) for j in range(n)] for x in X])
    paths, logps = [], []
    for path in itertools.product(range(n), repeat=T):
        lp = np.log(m.startprob_[path[0]]) + logb[0, path[0]]
        for t in range(1, T):
            lp += np.log(m.transmat_[path[t - 1], path[t]]) + logb[t, path[t]]
        paths.append(path)
        logps.append(lp)
    logps = np.array(logps)
    total = np.logaddexp.reduce(logps)
    weights = np.exp(logps - total)
    gamma = np.zeros((T, n))
    for path, w in zip(paths, weights):
        for t, q in enumerate(path):
            gamma[t, q] += w
    best = int(np.argmax(logps))
    return total, gamma, np.array(paths[best]), logps[best]


def cli_trace(binary, tmp_path, X, lengths, iterations=6):
    """`avmap hmm fit --init tmp_path/init.npz` by maximum likelihood (no floors): its log-likelihood per
    iteration; the model it wrote is tmp_path/cli.npz."""
    np.savez(tmp_path / "data.npz", X=X, lengths=np.array(lengths))
    out = subprocess.run([binary, "--json", "hmm", "fit", "--data", str(tmp_path / "data.npz"), "--init", str(tmp_path / "init.npz"),
                          "--iterations", str(iterations), "--tol", "0", "--variance-floor", "0", "--posterior-threshold", "0",
                          "-o", str(tmp_path / "cli.npz")], capture_output=True, text=True, check=True)
    return [json.loads(line)["log_likelihood"] for line in out.stdout.splitlines() if '"iteration"' in line]


@pytest.mark.parametrize("covariance_type", TYPES)
def test_score_and_decode_equal_a_brute_force_sum_over_paths(covariance_type):
    m = tiny_model(covariance_type)
    X = np.random.RandomState(1).normal(size=(5, 2)) + 0.5
    total, gamma, best, best_lp = brute_force(m, X)
    assert m.score(X) == pytest.approx(total, rel=1e-12)
    logprob, posteriors = m.score_samples(X)
    assert logprob == pytest.approx(total, rel=1e-12)
    np.testing.assert_allclose(posteriors, gamma, atol=1e-12)
    np.testing.assert_allclose(m.predict_proba(X), gamma, atol=1e-12)
    lp, states = m.decode(X)
    assert lp == pytest.approx(best_lp, rel=1e-12)
    np.testing.assert_array_equal(states, best)
    np.testing.assert_array_equal(m.predict(X), best)
    lp_map, states_map = m.decode(X, algorithm="map")
    np.testing.assert_array_equal(states_map, gamma.argmax(1))
    assert lp_map == pytest.approx(gamma.max(1).sum(), rel=1e-12)


def test_several_sequences_are_scored_separately():
    m = tiny_model("full")
    X = np.random.RandomState(2).normal(size=(7, 2))
    parts = [brute_force(m, X[:3])[0], brute_force(m, X[3:])[0]]
    assert m.score(X, lengths=[3, 4]) == pytest.approx(sum(parts), rel=1e-12)
    with pytest.raises(ValueError, match="doesn.t sum to 7 samples"):
        m.score(X, lengths=[3, 3])


@pytest.mark.parametrize("covariance_type", TYPES)
def test_covariance_shapes_and_semantics(covariance_type):
    m = tiny_model(covariance_type)
    stored = {"spherical": (2,), "diag": (2, 2), "full": (2, 2, 2), "tied": (2, 2)}[covariance_type]
    assert m._covars_.shape == stored
    full = m.covars_
    assert full.shape == (2, 2, 2)
    if covariance_type == "spherical":
        np.testing.assert_array_equal(full[1], 1.5 * np.eye(2))
    if covariance_type == "diag":
        np.testing.assert_array_equal(full[0], np.diag([0.8, 1.2]))
    if covariance_type == "tied":
        np.testing.assert_array_equal(full[0], full[1])
    X, _ = m.sample(300, random_state=3)
    fitted = hmm.GaussianHMM(n_components=2, covariance_type=covariance_type, n_iter=5, random_state=0).fit(X)
    # hmmlearn stores the fitted spherical variances as (N, d) with constant rows; set by hand, (N,) is kept as it is.
    assert fitted._covars_.shape == ((2, 2) if covariance_type == "spherical" else stored)
    assert fitted.covars_.shape == (2, 2, 2)
    assert fitted.means_.shape == (2, 2) and fitted.transmat_.shape == (2, 2) and fitted.startprob_.shape == (2,)
    assert fitted.n_features == 2


def test_fit_recovers_a_known_model():
    truth = hmm.GaussianHMM(n_components=3, covariance_type="full", init_params="")
    truth.startprob_ = np.array([0.5, 0.3, 0.2])
    truth.transmat_ = np.array([[0.9, 0.05, 0.05], [0.1, 0.8, 0.1], [0.05, 0.15, 0.8]])
    truth.means_ = np.array([[0.0, 0.0], [5.0, 5.0], [-5.0, 5.0]])
    truth.covars_ = np.array([np.eye(2), [[1.0, 0.5], [0.5, 1.0]], [[2.0, -0.3], [-0.3, 0.5]]])
    X, states = truth.sample(6000, random_state=4)
    # hmmlearn draws the initial startprob_ and transmat_ from a Dirichlet(1/N), which can start EM far from
    # a sticky chain; here they start uniform (set by hand, left out of init_params) and the means by k-means.
    model = hmm.GaussianHMM(n_components=3, covariance_type="full", n_iter=50, tol=1e-6, random_state=1, init_params="mc")
    model.startprob_, model.transmat_ = np.full(3, 1 / 3), np.full((3, 3), 1 / 3)
    model.fit(X)
    order = [int(np.argmin(((model.means_ - mu) ** 2).sum(1))) for mu in truth.means_]
    assert sorted(order) == [0, 1, 2]
    np.testing.assert_allclose(model.means_[order], truth.means_, atol=0.1)
    np.testing.assert_allclose(model.transmat_[np.ix_(order, order)], truth.transmat_, atol=0.03)
    np.testing.assert_allclose(model.covars_[order], truth.covars_, atol=0.15)
    assert model.monitor_.converged
    history = list(model.monitor_.history)
    assert all(b >= a - 1e-6 * abs(a) for a, b in zip(history, history[1:]))  # EM does not lower the likelihood
    assert (model.predict(X) == np.array(order)[states]).mean() > 0.99


def test_map_update_with_priors_equals_the_hand_computed_one():
    # One state: every posterior is 1, so the MAP update has a closed form.
    X = np.random.RandomState(5).normal(size=(40, 3)) * [1.0, 2.0, 0.5] + [1.0, -1.0, 3.0]
    mu0, w, a, b = np.array([0.5, 0.0, 2.0]), 4.0, 0.3, 3.0
    m = hmm.GaussianHMM(n_components=1, covariance_type="diag", means_prior=mu0, means_weight=w,
                        covars_prior=a, covars_weight=b, n_iter=1, init_params="stc")
    m.means_ = np.zeros((1, 3))
    m.fit(X)
    T = len(X)
    mean = (w * mu0 + X.sum(0)) / (w + T)
    var = (a + w * (mean - mu0) ** 2 + ((X - mean) ** 2).sum(0)) / (max(b - 1, 0) + T)
    np.testing.assert_allclose(m.means_[0], mean, rtol=1e-12)
    np.testing.assert_allclose(m._covars_[0], var, rtol=1e-10)
    # full: the inverse-Wishart form, weight max(b − d, 0)
    f = hmm.GaussianHMM(n_components=1, covariance_type="full", means_prior=mu0, means_weight=w,
                        covars_prior=a * np.eye(3), covars_weight=5.0, n_iter=1, init_params="stc")
    f.means_ = np.zeros((1, 3))
    f.fit(X)
    diff = X - mean
    cov = (a * np.eye(3) + w * np.outer(mean - mu0, mean - mu0) + diff.T @ diff) / (max(5.0 - 3, 0) + T)
    np.testing.assert_allclose(f.covars_[0], cov, rtol=1e-10)


def test_dirichlet_priors_on_start_and_transitions():
    m = tiny_model("diag")
    X = np.random.RandomState(6).normal(size=(4, 2))
    _, gamma, _, _ = brute_force(m, X)
    prior = np.array([3.0, 1.5])
    m.startprob_prior = prior
    m.params = "s"
    m.n_iter = 1
    m.fit(X)
    expected = np.maximum(prior - 1 + gamma[0], 0)
    np.testing.assert_allclose(m.startprob_, expected / expected.sum(), rtol=1e-12)


def test_params_and_init_params():
    m = tiny_model("diag")
    X, _ = m.sample(200, random_state=7)
    start = {k: getattr(m, k).copy() for k in ("startprob_", "transmat_", "means_", "_covars_")}
    m.params = "m"
    m.n_iter = 3
    m.fit(X)
    for k in ("startprob_", "transmat_", "_covars_"):
        np.testing.assert_array_equal(getattr(m, k), start[k])  # not in params: untouched
    assert not np.allclose(m.means_, start["means_"])
    # init_params without 'm': the means set by the user are the starting point
    u = hmm.GaussianHMM(n_components=2, covariance_type="diag", init_params="stc", params="", n_iter=1, random_state=3)
    u.means_ = np.array([[9.0, 9.0], [-9.0, -9.0]])
    u.fit(X)
    np.testing.assert_array_equal(u.means_, [[9.0, 9.0], [-9.0, -9.0]])
    # startprob_ and transmat_ as hmmlearn initialises them: Dirichlet(1/N) draws from the random_state, in that order.
    rng = np.random.RandomState(3)
    np.testing.assert_array_equal(u.startprob_, rng.dirichlet([0.5, 0.5]))
    np.testing.assert_array_equal(u.transmat_, rng.dirichlet([0.5, 0.5], size=2))


def test_sampling_follows_the_model():
    m = tiny_model("full")
    X, states = m.sample(20000, random_state=8)
    assert X.shape == (20000, 2) and states.shape == (20000,)
    frequencies = np.bincount(states, minlength=2) / len(states)
    np.testing.assert_allclose(frequencies, m.get_stationary_distribution(), atol=0.02)
    for j in range(2):
        np.testing.assert_allclose(X[states == j].mean(0), m.means_[j], atol=0.05)
        np.testing.assert_allclose(np.cov(X[states == j].T), m.covars_[j], atol=0.08)
    again, _ = m.sample(5, random_state=8)
    np.testing.assert_array_equal(again, X[:5])  # the same seed, the same stream
    pi = m.get_stationary_distribution()
    np.testing.assert_allclose(pi @ m.transmat_, pi, atol=1e-12)


def test_aic_and_bic():
    m = tiny_model("diag")
    X = np.random.RandomState(9).normal(size=(30, 2))
    n = 1 + 2 + 4 + 4  # start, transitions, means, diagonal variances
    assert m.aic(X) == pytest.approx(-2 * m.score(X) + 2 * n)
    assert m.bic(X) == pytest.approx(-2 * m.score(X) + n * np.log(30))


def test_errors_are_value_errors_with_avmap_messages():
    m = tiny_model("diag")
    with pytest.raises(ValueError, match="X has 3 features, the model 2"):
        m.score(np.zeros((4, 3)))
    bad = np.zeros((4, 2))
    bad[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"X: NaN or infinite value at index \(2, 1\)"):
        m.score(bad)
    with pytest.raises(ValueError, match="not fitted"):
        hmm.GaussianHMM().score(np.zeros((3, 1)))
    with pytest.raises(ValueError, match="covariance_type must be one of"):
        hmm.GaussianHMM(covariance_type="banded").fit(np.zeros((5, 1)))


def test_save_and_load(tmp_path):
    m = tiny_model("full")
    X = np.random.RandomState(10).normal(size=(6, 2))
    path = tmp_path / "model.npz"
    m.save(path)
    back = hmm.load(path)
    assert back.covariance_type == "full"
    assert back.score(X) == pytest.approx(m.score(X), rel=1e-13)
    with pytest.raises(ValueError, match="missing.npz"):
        hmm.load(tmp_path / "missing.npz")


def test_the_cli_gives_the_same_log_likelihood_trace(tmp_path):
    binary = os.environ.get("AVMAP_BINARY")
    if not binary:
        pytest.skip("AVMAP_BINARY not set")
    truth = tiny_model("full")
    X, _ = truth.sample(400, random_state=11)
    lengths = [100, 150, 150]
    init = hmm.GaussianHMM(n_components=2, covariance_type="full", n_iter=0, random_state=2).fit(X, lengths)
    init.save(tmp_path / "init.npz")
    cli = cli_trace(binary, tmp_path, X, lengths)
    # Maximum likelihood on both sides: no priors, no floors.
    py = hmm.load(tmp_path / "init.npz", n_iter=6, tol=-np.inf, covars_prior=0.0, covars_weight=1.0)
    py.fit(X, lengths)
    np.testing.assert_allclose(list(py.monitor_.history), cli, rtol=1e-10)
    cli_model = hmm.load(tmp_path / "cli.npz")
    np.testing.assert_allclose(py.means_, cli_model.means_, rtol=1e-8)
    np.testing.assert_allclose(py.covars_, cli_model.covars_, rtol=1e-8)
    np.testing.assert_allclose(py.transmat_, cli_model.transmat_, rtol=1e-8)


# GMMHMM ---------------------------------------------------------------------

def tiny_mixture(covariance_type, seed=0):
    """Two states, two mixtures, two dimensions, every parameter set."""
    rng = np.random.RandomState(seed)
    m = hmm.GMMHMM(n_components=2, n_mix=2, covariance_type=covariance_type, init_params="")
    m.startprob_ = np.array([0.6, 0.4])
    m.transmat_ = np.array([[0.7, 0.3], [0.2, 0.8]])
    m.weights_ = np.array([[0.3, 0.7], [0.5, 0.5]])
    m.means_ = np.array([[[0.0, 1.0], [1.0, 0.0]], [[2.0, -1.0], [-1.0, -2.0]]])
    a = rng.normal(size=(2, 2, 2, 2)) * 0.3
    full = np.array([[x @ x.T + np.eye(2) for x in s] for s in a])
    m.covars_ = {"spherical": np.array([[0.8, 1.5], [1.1, 0.7]]), "diag": np.array([[[0.8, 1.2], [1.5, 0.6]], [[1.0, 0.9], [0.7, 1.3]]]),
                 "full": full, "tied": full[:, 0]}[covariance_type]
    return m


def mixture_logpdf(m, x, state):
    return np.logaddexp.reduce([np.log(m.weights_[state, k]) + gaussian_logpdf(x, m.means_[state, k], m._component_covariance(state, k))
                                for k in range(m.n_mix)])


@pytest.mark.parametrize("covariance_type", TYPES)
def test_gmmhmm_score_equals_a_brute_force_sum_over_paths(covariance_type):
    m = tiny_mixture(covariance_type)
    m._check()
    X = np.random.RandomState(12).normal(size=(4, 2))
    logb = np.array([[mixture_logpdf(m, x, j) for j in range(2)] for x in X])
    total = np.logaddexp.reduce([np.log(m.startprob_[p[0]]) + logb[0, p[0]] +
                                 sum(np.log(m.transmat_[p[t - 1], p[t]]) + logb[t, p[t]] for t in range(1, 4))
                                 for p in itertools.product(range(2), repeat=4)])
    assert m.score(X) == pytest.approx(total, rel=1e-12)
    assert m.predict_proba(X).shape == (4, 2)
    np.testing.assert_allclose(m.predict_proba(X).sum(1), 1.0, atol=1e-12)
    X2, states = m.sample(50, random_state=1)
    assert X2.shape == (50, 2) and states.shape == (50,)
    fitted = hmm.GMMHMM(n_components=2, n_mix=2, covariance_type=covariance_type, n_iter=4, random_state=0).fit(X2)
    assert fitted.covars_.shape == m.covars_.shape and fitted.means_.shape == (2, 2, 2) and fitted.weights_.shape == (2, 2)


def test_gmmhmm_centres_its_covariances_on_the_updated_means():
    # One state, one mixture, a start mean far from the data: after one iteration the covariance is the
    # sample covariance (hmmlearn 0.3.3 would give it plus Δμ Δμᵀ, Δμ the change of the mean).
    X = np.random.RandomState(13).normal(size=(500, 2)) @ np.array([[1.0, 0.3], [0.0, 0.5]]) + [4.0, -3.0]
    for covariance_type in ("full", "diag", "tied"):
        m = hmm.GMMHMM(n_components=1, n_mix=1, covariance_type=covariance_type, n_iter=1, init_params="stwc")
        m.means_ = np.zeros((1, 1, 2))
        m.fit(X)
        sample = np.cov(X.T, bias=True)
        np.testing.assert_allclose(m.means_[0, 0], X.mean(0), rtol=1e-12)
        got = {"full": lambda: m.covars_[0, 0], "tied": lambda: m.covars_[0], "diag": lambda: np.diag(m.covars_[0, 0])}[covariance_type]()
        want = sample if covariance_type != "diag" else np.diag(np.diag(sample))
        np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12)
    # spherical: hmmlearn's default prior gives Σ|x − μ|² / (d·(n + 1) − M)
    s = hmm.GMMHMM(n_components=1, n_mix=1, covariance_type="spherical", n_iter=1, init_params="stwc")
    s.means_ = np.zeros((1, 1, 2))
    s.fit(X)
    assert s.covars_[0, 0] == pytest.approx(((X - X.mean(0)) ** 2).sum() / (2 * (500 + 1) - 1), rel=1e-10)


def test_gmmhmm_weights_prior():
    X = np.random.RandomState(14).normal(size=(30, 1))
    m = hmm.GMMHMM(n_components=1, n_mix=2, covariance_type="diag", n_iter=1, init_params="", params="w", weights_prior=3.0)
    m.startprob_, m.transmat_, m.weights_ = np.array([1.0]), np.array([[1.0]]), np.array([[0.5, 0.5]])
    m.means_ = np.array([[[-1.0], [1.0]]])
    m.covars_ = np.ones((1, 2, 1))
    logw = np.array([[np.log(0.5) + gaussian_logpdf(x, np.array([mu]), np.eye(1)) for mu in (-1.0, 1.0)] for x in X])
    gamma = np.exp(logw - np.logaddexp.reduce(logw, axis=1)[:, None])
    m.fit(X)
    expected = (gamma.sum(0) + 2.0) / (30 + 4.0)
    np.testing.assert_allclose(m.weights_[0], expected, rtol=1e-12)


def test_gmmhmm_equals_the_cli(tmp_path):
    binary = os.environ.get("AVMAP_BINARY")
    if not binary:
        pytest.skip("AVMAP_BINARY not set")
    truth = tiny_mixture("full")
    X, _ = truth.sample(600, random_state=15)
    lengths = [200, 200, 200]
    init = hmm.GMMHMM(n_components=2, n_mix=2, covariance_type="full", n_iter=0, random_state=3).fit(X, lengths)
    init.save(tmp_path / "init.npz")
    cli = cli_trace(binary, tmp_path, X, lengths)
    py = hmm.load(tmp_path / "init.npz", n_iter=6, tol=-np.inf)  # hmmlearn's default priors: maximum likelihood for full
    assert isinstance(py, hmm.GMMHMM)
    py.fit(X, lengths)
    np.testing.assert_allclose(list(py.monitor_.history), cli, rtol=1e-10)
    back = hmm.load(tmp_path / "cli.npz")
    np.testing.assert_allclose(py.weights_, back.weights_, rtol=1e-8)
    np.testing.assert_allclose(py.means_, back.means_, rtol=1e-8)
    np.testing.assert_allclose(py.covars_, back.covars_, rtol=1e-8)


@pytest.mark.parametrize("covariance_type", TYPES)
def test_variance_floor_holds_for_every_stored_form(covariance_type):
    X = np.random.RandomState(16).normal(size=(200, 2)) * [1.0, 3.0]
    floor = 0.5 * X.var(0)
    for model in (hmm.GaussianHMM(n_components=2, covariance_type=covariance_type, n_iter=2, random_state=0, variance_floor=0.5),
                  hmm.GMMHMM(n_components=2, n_mix=2, covariance_type=covariance_type, n_iter=2, random_state=0, variance_floor=0.5)):
        model.fit(X)
        c = model._covars_
        if covariance_type == "diag":
            assert np.all(c >= floor - 1e-12)
        elif covariance_type == "spherical":
            assert np.all(c >= floor.mean() - 1e-12)
        else:
            assert np.all(np.diagonal(c, axis1=-2, axis2=-1) >= floor - 1e-12)


def test_arrays_in_every_layout_give_the_same_fit_and_c_order_is_not_copied():
    """A C-ordered float64 X is used where it lies (the engine's data holds a reference to it); F-ordered,
    strided and non-float64 X are converted once, to the same numbers."""
    import sys

    from avmap import _avmap

    X, _ = tiny_model("diag").sample(300, random_state=2)
    X = np.ascontiguousarray(X)
    fits = []
    for variant in (X, np.asfortranarray(X), np.repeat(X, 2, axis=1)[:, ::2], X.astype(np.float32).astype(np.float64),
                    X.tolist()):
        m = tiny_model("diag")
        m.n_iter, m.tol = 5, 0.0
        m.fit(variant)
        fits.append((m.means_.copy(), m.covars_.copy(), list(m.monitor_.history)))
    for means, covars, history in fits[1:3]:  # the same values in another layout
        np.testing.assert_array_equal(means, fits[0][0])
        np.testing.assert_array_equal(covars, fits[0][1])
        assert history == fits[0][2]
    np.testing.assert_allclose(fits[4][0], fits[0][0], rtol=0, atol=0)  # a list of lists: converted
    m = tiny_model("diag")
    model = m._engine_model()
    before = sys.getrefcount(X)
    trainer = _avmap.Trainer(X, [len(X)], model)
    assert sys.getrefcount(X) == before + 1  # held, not copied
    del trainer
    assert sys.getrefcount(X) == before
    F = np.asfortranarray(X)
    before = sys.getrefcount(F)
    trainer = _avmap.Trainer(F, [len(F)], model)
    assert sys.getrefcount(F) == before  # copied into the engine's layout
    del trainer
