"""Gaussian hidden Markov models with hmmlearn's API, on avmap's engine.

``avmap.hmm.GaussianHMM`` and ``GMMHMM`` take hmmlearn 0.3.3's constructor
parameters, attributes and methods and behave as hmmlearn does (measured
against hmmlearn itself: ``ctest -R peer_hmmlearn``): the initialisation
(startprob_ and transmat_ drawn from the same Dirichlet as hmmlearn's, from
the same random stream), the checks and their messages, the warnings
through Python's ``logging`` on hmmlearn's logger ``hmmlearn.base`` (so
that code which configures that logger configures these), every covariance
form hmmlearn's setters accept, ``min_covar`` (added to the data covariance
that initialises the covariances) and the hooks hmmlearn subclasses
override: ``_init(X, lengths=None)``, ``_check()``,
``_get_n_fit_scalars_per_param()``, ``_generate_sample_from_state(state,
random_state)``, ``_compute_log_likelihood(X)`` (override it and avmap runs
its forward-backward on your emissions), ``_do_mstep(stats)``,
``_needs_init(code, name)``. The E-step (emission densities,
forward-backward, expected counts and the per-component statistics) runs in
avmap's C++ engine on its threads with the GIL released; the M-step is
hmmlearn's MAP update with its priors and defaults, in NumPy, written on the
centred statistics (no cancellation of raw second moments).

Deliberate differences, each with an opt-in that reproduces hmmlearn
(``hmmlearn_compat=True``):

* initial means: avmap's k-means++ and Lloyd iterations (seeded by
  ``random_state``) instead of scikit-learn's ``KMeans(n_init=10)``; with
  ``hmmlearn_compat=True`` scikit-learn's KMeans is called as hmmlearn calls
  it (scikit-learn must be installed), and the initial models are
  hmmlearn's;
* ``GMMHMM``: hmmlearn 0.3.3 accumulates the covariance statistics about
  the means *before* the M-step, so its update is Σ = Σ_ML + ΔμΔμᵀ; avmap
  centres them on the updated means (the maximum-likelihood update, as its
  GaussianHMM, its C++ engine and HTK do); ``hmmlearn_compat=True`` uses the
  old means, as hmmlearn; and ``aic``/``bic`` count N·(M − 1) free mixture
  weights (hmmlearn, and ``hmmlearn_compat=True``: M − 1).

``implementation`` ("log", "scaling") is accepted and does not change the
result: avmap's scaled forward-backward falls back to the log domain where
it would underflow. Extras: ``n_threads`` (0: all cores),
``posterior_threshold`` (posteriors at most this are left out of the mean and
covariance statistics; 0 keeps all, as hmmlearn), ``variance_floor`` (every
variance at least this fraction of the data's variance along its dimension
after each M-step; 0: off, as hmmlearn), ``save(path)`` and :func:`load`.
Not provided: hmmlearn's ``CategoricalHMM``, ``MultinomialHMM``,
``PoissonHMM`` and variational models, and overriding
``_accumulate_sufficient_statistics`` (the engine computes the statistics).
"""

import logging
import string
import sys
from collections import deque

import numpy as np

from . import _avmap
from ._checks import count, number, real_array

__all__ = ["GaussianHMM", "GMMHMM", "ConvergenceMonitor", "NotFittedError", "load"]

_log = logging.getLogger("hmmlearn.base")

COVARIANCE_TYPES = frozenset(("spherical", "diag", "full", "tied"))
DECODER_ALGORITHMS = frozenset(("viterbi", "map"))

try:  # scikit-learn's, when it is there, so that `except NotFittedError` catches both
    from sklearn.exceptions import NotFittedError
except ImportError:  # pragma: no cover - exercised where scikit-learn is absent
    class NotFittedError(ValueError, AttributeError):
        """Raised by a method that needs a fitted model (scikit-learn's exception, without scikit-learn)."""


def _check_random_state(seed):
    """scikit-learn's check_random_state: None (the global RandomState), an int, or a RandomState."""
    if seed is None or seed is np.random:
        return np.random.mtrand._rand
    if isinstance(seed, (int, np.integer)):
        return np.random.RandomState(seed)
    if isinstance(seed, np.random.RandomState):
        return seed
    raise ValueError(f"{seed!r} cannot be used to seed a numpy.random.RandomState instance")


def _check_is_fitted(model, attribute):
    if not hasattr(model, attribute):
        raise NotFittedError(f"This {type(model).__name__} instance is not fitted yet. Call 'fit' with appropriate arguments "
                             "before using this estimator.")


class ConvergenceMonitor:
    """hmmlearn's monitor: ``history`` (log-likelihoods), ``iter``, ``converged``.

    EM has converged when ``n_iter`` iterations are done or the gain between
    the last two log-likelihoods is below ``tol``. A fall of more than
    √ε is logged ("Model is not converging. …"), as hmmlearn does.
    """

    _template = "{iter:>10d} {log_prob:>16.4f} {delta:>+16.4f}"

    def __init__(self, tol, n_iter, verbose):
        self.tol = tol
        self.n_iter = n_iter
        self.verbose = verbose
        self.history = deque()
        self.iter = 0

    def __repr__(self):
        params = sorted(dict(vars(self), history=list(self.history)).items())
        return f"{type(self).__name__}(" + ", ".join(f"{k}={v!r}" for k, v in params) + ")"

    def _reset(self):
        self.iter = 0
        self.history.clear()

    def report(self, log_prob):
        if self.verbose:
            delta = log_prob - self.history[-1] if self.history else np.nan
            print(self._template.format(iter=self.iter + 1, log_prob=log_prob, delta=delta), file=sys.stderr)
        precision = np.finfo(float).eps ** (1 / 2)
        if self.history and (log_prob - self.history[-1]) < -precision:
            delta = log_prob - self.history[-1]
            _log.warning(f"Model is not converging.  Current: {log_prob} is not greater than {self.history[-1]}. Delta is {delta}")
        self.history.append(log_prob)
        self.iter += 1

    @property
    def converged(self):
        return self.iter == self.n_iter or (len(self.history) >= 2 and self.history[-1] - self.history[-2] < self.tol)


# ---- covariance forms (hmmlearn's rules and messages) ----

def _validate_covars(covars, covariance_type, n_components):
    """What GaussianHMM's covars_ setter accepts (hmmlearn._utils._validate_covars)."""
    if covariance_type == "spherical":
        if len(covars) != n_components:
            raise ValueError("'spherical' covars have length n_components")
        if np.any(covars <= 0):
            raise ValueError("'spherical' covars must be positive")
        if covars.ndim == 2 and not np.all(covars == covars[:, :1]):
            raise ValueError("'spherical' covars given as (n_components, n_features) must have constant rows")
    elif covariance_type == "tied":
        if covars.ndim != 2 or covars.shape[0] != covars.shape[1]:
            raise ValueError("'tied' covars must have shape (n_dim, n_dim)")
        if not np.allclose(covars, covars.T) or np.any(np.linalg.eigvalsh(covars) <= 0):
            raise ValueError("'tied' covars must be symmetric, positive-definite")
    elif covariance_type == "diag":
        if covars.ndim != 2:
            raise ValueError("'diag' covars must have shape (n_components, n_dim)")
        if np.any(covars <= 0):
            raise ValueError("'diag' covars must be positive")
    elif covariance_type == "full":
        if covars.ndim != 3 or covars.shape[1] != covars.shape[2]:
            raise ValueError("'full' covars must have shape (n_components, n_dim, n_dim)")
        for n, cv in enumerate(covars):
            if not np.allclose(cv, cv.T) or np.any(np.linalg.eigvalsh(cv) <= 0):
                raise ValueError(f"component {n} of 'full' covars must be symmetric, positive-definite")
    else:
        raise ValueError("covariance_type must be one of 'spherical', 'tied', 'diag', 'full'")


def _distribute_covar(cv, covariance_type, n_components):
    """One (d, d) covariance in each type's stored form, as hmmlearn initialises them."""
    if covariance_type == "spherical":
        return np.tile(cv.mean() * np.ones(cv.shape[1]), (n_components, 1))
    if covariance_type == "tied":
        return cv
    if covariance_type == "diag":
        return np.tile(np.diag(cv), (n_components, 1))
    if covariance_type == "full":
        return np.tile(cv, (n_components, 1, 1))
    raise ValueError("covariance_type must be one of 'spherical', 'tied', 'diag', 'full'")


def _spherical_values(c):
    """The one variance of each component of a spherical covars: (N,) or (N, d) with constant rows."""
    return c if c.ndim == 1 else c[:, 0]


def _fill_covars(covars, covariance_type, n_components, n_features):
    """Full (N, d, d) matrices of any stored form (hmmlearn's fill_covars, with (N, d) spherical forms too)."""
    if covariance_type == "full":
        return covars
    if covariance_type == "diag":
        return np.array([np.diag(c) for c in covars])
    if covariance_type == "tied":
        return np.tile(covars, (n_components, 1, 1))
    return np.eye(n_features)[None, :, :] * _spherical_values(covars)[:, None, None]


def _factorable(cv):
    """Whether the engine factors cv: Cholesky succeeds with every pivot above 1e-10 of its diagonal entry
    (kernels::try_cholesky; NumPy's Cholesky alone accepts numerically singular matrices)."""
    try:
        lower = np.linalg.cholesky(cv)
    except np.linalg.LinAlgError:
        return False
    return bool(np.all(np.diag(lower) ** 2 > 1e-10 * np.diag(cv)))


def _engine_full(covars):
    """Full matrices for the engine's densities. As hmmlearn's density does, a matrix that cannot be factored gets
    1e-7 on its diagonal (hmmlearn: where NumPy's Cholesky fails; here also where a pivot is below 1e-10 of its
    diagonal entry, which the engine refuses), and more, tenfold at a time, while it still cannot; the stored
    parameters are not changed."""
    out = np.array(covars, dtype=np.float64, copy=True)
    flat = out.reshape(-1, out.shape[-1], out.shape[-1])
    for i, cv in enumerate(flat):
        jitter = 1e-7
        while not _factorable(flat[i]) and jitter < 1e3 * max(1.0, float(np.abs(np.diag(cv)).max())):
            flat[i] = cv + jitter * np.eye(len(cv))
            jitter *= 10
    return out


def _normalize(a, axis=None):
    """hmmlearn.utils.normalize: rows (or the vector) scaled to sum 1, all-zero ones left as they are."""
    total = a.sum(axis)
    if axis is not None and a.ndim > 1:
        total = np.expand_dims(total, axis)
        total[total == 0] = 1
    elif total == 0:
        total = 1
    a /= total


def _kmeans(X, k, random_state, iterations=300):
    """avmap's initial means: k-means++ seeding (Arthur & Vassilvitskii 2007) and Lloyd iterations."""
    n = len(X)
    centres = [X[random_state.randint(n)]]
    d2 = ((X - centres[0]) ** 2).sum(1)
    for _ in range(1, k):
        total = d2.sum()
        i = random_state.randint(n) if total <= 0 else int(np.searchsorted(np.cumsum(d2), random_state.rand() * total))
        centres.append(X[min(i, n - 1)])
        d2 = np.minimum(d2, ((X - centres[-1]) ** 2).sum(1))
    centres = np.array(centres)
    labels = None
    for _ in range(iterations):
        distances = (X ** 2).sum(1)[:, None] - 2 * X @ centres.T + (centres ** 2).sum(1)[None, :]
        new = distances.argmin(1)
        if labels is not None and np.array_equal(new, labels):
            break
        labels = new
        for j in range(k):
            members = X[labels == j]
            if len(members):
                centres[j] = members.mean(0)
    return centres


def _sklearn_kmeans(n_clusters, random_state):
    """scikit-learn's KMeans as hmmlearn calls it (hmmlearn_compat=True)."""
    try:
        from sklearn import cluster
    except ImportError:
        raise ValueError("hmmlearn_compat=True initialises the means with scikit-learn's KMeans, as hmmlearn does: install "
                         "scikit-learn (Debian: python3-sklearn), or give the means and leave 'm' out of init_params") from None
    return cluster.KMeans(n_clusters=n_clusters, random_state=random_state, n_init=10)


def _as_frames(X):
    X = real_array(X, "X", min_rows=0)
    if X.ndim != 2:
        raise ValueError(f"Expected a 2-dimensional array (n_samples, n_features), got {X.ndim} dimension(s)")
    if X.shape[0] == 0:
        raise ValueError("Found an array with 0 samples")
    return X


def _as_lengths(X, lengths):
    if lengths is None:
        return [len(X)]
    lengths = real_array(lengths, "lengths", min_rows=0).ravel()
    if not np.all(lengths == np.floor(lengths)):
        raise ValueError(f"lengths must be whole numbers, got {lengths}")
    lengths = [int(n) for n in lengths]
    if any(n < 1 for n in lengths):
        raise ValueError(f"lengths must be positive, got {lengths}")
    if sum(lengths) != len(X):
        raise ValueError(f"lengths array {lengths} doesn't sum to {len(X)} samples")
    return lengths


class _BaseHMM:
    """What GaussianHMM and GMMHMM share (hmmlearn's BaseHMM): fit, scoring, decoding, sampling, the monitor,
    the start and transition parameters and their MAP update. The emission model is the subclass's: its
    parameters, their initialisation and checks, the engine's model of them and their M-step."""

    def __init__(self, n_components, startprob_prior, transmat_prior, algorithm, random_state, n_iter, tol, verbose, params,
                 init_params, implementation, n_threads, posterior_threshold, variance_floor, hmmlearn_compat):
        self.n_components = n_components
        self.startprob_prior = startprob_prior
        self.transmat_prior = transmat_prior
        self.algorithm = algorithm
        self.random_state = random_state
        self.n_iter = n_iter
        self.tol = tol
        self.verbose = verbose
        self.params = params
        self.init_params = init_params
        self.implementation = implementation
        self.n_threads = n_threads
        self.posterior_threshold = posterior_threshold
        self.variance_floor = variance_floor
        self.hmmlearn_compat = hmmlearn_compat
        self.monitor_ = ConvergenceMonitor(tol, n_iter, verbose)

    # hmmlearn's estimator protocol ------------------------------------------------------------

    def get_params(self, deep=True):
        """The constructor's parameters (scikit-learn's estimator protocol, as hmmlearn's models have it)."""
        import inspect
        names = [p for p in inspect.signature(type(self).__init__).parameters if p != "self"]
        return {name: getattr(self, name) for name in names}

    def set_params(self, **params):
        for name, value in params.items():
            if name not in self.get_params():
                raise ValueError(f"Invalid parameter {name!r} for estimator {self!r}")
            setattr(self, name, value)
        return self

    def __repr__(self):
        # scikit-learn's: the parameters that differ from their defaults, in the constructor's order.
        import inspect
        defaults = {k: p.default for k, p in inspect.signature(type(self).__init__).parameters.items() if k != "self"}
        changed = []
        for k, v in self.get_params().items():
            default = defaults.get(k, inspect.Parameter.empty)
            try:
                same = bool(np.all(v == default)) and type(v) == type(default)
            except Exception:
                same = False
            if not same:
                changed.append(f"{k}={v!r}")
        return f"{type(self).__name__}({', '.join(changed)})"

    # Initialisation and checks --------------------------------------------------------------

    def _needs_init(self, code, name):
        if code in self.init_params:
            if hasattr(self, name):
                _log.warning("Even though the %r attribute is set, it will be overwritten during initialization because "
                             "'init_params' contains %r", name, code)
            return True
        return not hasattr(self, name)

    def _check_and_set_n_features(self, X):
        _, n_features = X.shape
        if hasattr(self, "n_features"):
            if self.n_features != n_features:
                raise ValueError(f"Unexpected number of dimensions, got {n_features} but expected {self.n_features}")
        else:
            self.n_features = n_features

    def _check_settings(self, X):
        """avmap's checks of the numeric settings, before anything of their size is allocated."""
        if self.covariance_type not in COVARIANCE_TYPES:
            raise ValueError(f"covariance_type must be one of {COVARIANCE_TYPES}")
        n = count(self.n_components, "n_components")
        m = count(getattr(self, "n_mix", 1), "n_mix")
        if n * m > len(X):
            raise ValueError(f"n_components={n} × n_mix={m} components for {len(X)} samples (at most one per sample)")
        count(self.n_iter, "n_iter", 0)
        if not isinstance(self.tol, (int, float, np.floating, np.integer)) or np.isnan(self.tol):
            raise ValueError(f"tol: {self.tol!r} must be a number (-inf: never stop early)")
        number(self.min_covar, "min_covar", 0.0)
        number(self.variance_floor, "variance_floor", 0.0)
        number(self.posterior_threshold, "posterior_threshold", 0.0, 1.0)
        count(self.n_threads, "n_threads", 0, _avmap.max_threads())

    def _init(self, X, lengths=None):
        """hmmlearn's BaseHMM._init: startprob_ and transmat_ from a Dirichlet(1/N) of the random_state, and a warning
        when the data have fewer values than the model free parameters."""
        self._check_and_set_n_features(X)
        init = 1.0 / self.n_components
        random_state = _check_random_state(self.random_state)
        if self._needs_init("s", "startprob_"):
            self.startprob_ = random_state.dirichlet(np.full(self.n_components, init))
        if self._needs_init("t", "transmat_"):
            self.transmat_ = random_state.dirichlet(np.full(self.n_components, init), size=self.n_components)
        per_param = self._get_n_fit_scalars_per_param()
        if per_param is not None:
            n_fit_scalars = sum(per_param.get(p, 0) for p in self.params)
            if X.size < n_fit_scalars:
                _log.warning("Fitting a model with %d free scalar parameters with only %d data points will result in a "
                             "degenerate solution.", n_fit_scalars, X.size)

    def _check_sum_1(self, name):
        s = getattr(self, name).sum(axis=-1)
        if not np.allclose(s, 1):
            raise ValueError(f"{name} must sum to 1 (got {s:.4f})" if s.ndim == 0
                             else f"{name} rows must sum to 1 (got row sums of {s})" if s.ndim == 1
                             else "Expected 1D or 2D array")

    def _check(self):
        self.startprob_ = np.asarray(self.startprob_)
        if len(self.startprob_) != self.n_components:
            raise ValueError("startprob_ must have length n_components")
        self._check_sum_1("startprob_")
        self.transmat_ = np.asarray(self.transmat_)
        if self.transmat_.shape != (self.n_components, self.n_components):
            raise ValueError("transmat_ must have shape (n_components, n_components)")
        self._check_sum_1("transmat_")
        if self.covariance_type not in COVARIANCE_TYPES:
            raise ValueError(f"covariance_type must be one of {COVARIANCE_TYPES}")

    # The engine -----------------------------------------------------------------------------

    def _engine_model(self):
        """The parameters as the engine's GMM-HMM (full or diagonal components)."""
        raise NotImplementedError

    def _engine_emissions(self):
        """Whether the emissions are the engine's (and not a subclass's own _compute_log_likelihood)."""
        return type(self)._compute_log_likelihood in _ENGINE_EMISSIONS

    def _posteriors(self, X, lengths):
        """(per-sequence log-likelihoods, state posteriors n_samples × n_components)."""
        if self._engine_emissions():
            logprobs, gamma = _avmap.posteriors(X, lengths, self._engine_model(), threads=self.n_threads)
            return logprobs, gamma.reshape(len(X), self.n_components, -1).sum(2)
        logprobs, gamma, _, _ = _avmap.chain_posteriors(self._compute_log_likelihood(X), lengths, self.startprob_, self.transmat_,
                                                        threads=self.n_threads)
        return logprobs, gamma

    def _do_estep(self, X, lengths):
        """(statistics, log-likelihood) of one E-step: the engine's per-component sums, in hmmlearn's names and in the
        centred form the M-step uses ("mean": x̄, "centred": the covariance about it)."""
        if self._engine_emissions():
            e = self._trainer.e_step(self._engine_model())  # _avmap.ExpectedStatistics
            logprobs, start, trans, post, mean, centred = e.log_likelihood, e.start, e.trans, e.occupancy, e.means, e.covariances
        else:
            logprobs, gamma, start, trans = _avmap.chain_posteriors(self._compute_log_likelihood(X), lengths, self.startprob_,
                                                                    self.transmat_, threads=self.n_threads)
            post, mean, centred = self._statistics_from_posteriors(X, gamma)
        return self._emission_statistics(len(lengths), start, trans, post, mean, centred), float(np.sum(logprobs))

    def _statistics_from_posteriors(self, X, gamma):
        """Per-state occupancy, mean and centred covariance (two-pass) from state posteriors (n_mix 1)."""
        post = gamma.sum(0)
        safe = np.where(post > 0, post, 1)
        mean = (gamma.T @ X) / safe[:, None]
        full = self.covariance_type in ("full", "tied")
        centred = []
        for j in range(self.n_components):
            dx = X - mean[j]
            centred.append((gamma[:, j, None] * dx).T @ dx / safe[j] if full else (gamma[:, j, None] * dx * dx).sum(0) / safe[j])
        return post[:, None], mean[:, None], np.array(centred)[:, None]

    # hmmlearn's M-step of the chain ------------------------------------------------------------

    def _do_mstep(self, stats):
        # The Dirichlet MAP of the start and transition probabilities; zeros stay zeros (left-right models).
        if "s" in self.params:
            startprob = np.maximum(self.startprob_prior - 1 + stats["start"], 0)
            self.startprob_ = np.where(self.startprob_ == 0, 0, startprob)
            _normalize(self.startprob_)
        if "t" in self.params:
            transmat = np.maximum(self.transmat_prior - 1 + stats["trans"], 0)
            self.transmat_ = np.where(self.transmat_ == 0, 0, transmat)
            _normalize(self.transmat_, axis=1)

    def _floor_variances(self):
        # Every stored form: diagonals last, matrices in the last two axes.
        floor = self.variance_floor * self._data_variance
        c = self._covars_
        if self.covariance_type == "diag":
            np.maximum(c, floor, out=c)
        elif self.covariance_type == "spherical":
            np.maximum(c, floor.mean(), out=c)
        else:
            i = np.arange(c.shape[-1])
            c[..., i, i] = np.maximum(c[..., i, i], floor)

    # Fitting --------------------------------------------------------------------------------

    def fit(self, X, lengths=None):
        """Estimate the parameters by EM (after initialising those in ``init_params``). Returns self."""
        X = _as_frames(X)
        lengths = _as_lengths(X, lengths)
        self._check_settings(X)
        self._init(X, lengths)
        self._check()
        self._data_variance = X.var(0)
        self.monitor_._reset()
        if self.n_iter > 0 and self._engine_emissions():
            # The engine's E-step with its buffers kept between iterations.
            self._trainer = _avmap.Trainer(X, lengths, self._engine_model(), posterior_threshold=self.posterior_threshold,
                                           threads=self.n_threads)
        try:
            for _ in range(self.n_iter):
                stats, logprob = self._do_estep(X, lengths)
                self._do_mstep(stats)
                if self.variance_floor > 0 and "c" in self.params:
                    self._floor_variances()
                self.monitor_.report(logprob)
                if self.monitor_.converged:
                    break
                if (self.transmat_.sum(axis=1) == 0).any():
                    _log.warning("Some rows of transmat_ have zero sum because no transition from the state was ever observed.")
        finally:
            self._trainer = None
        return self

    # Inference ------------------------------------------------------------------------------

    def score(self, X, lengths=None):
        """log p(X | model), summed over the sequences."""
        return self._score(X, lengths, False)[0]

    def score_samples(self, X, lengths=None):
        """(log p(X | model), state posteriors (n_samples, n_components))."""
        return self._score(X, lengths, True)

    def _score(self, X, lengths, posteriors):
        _check_is_fitted(self, "startprob_")
        self._check()
        X = _as_frames(X)
        lengths = _as_lengths(X, lengths)
        if not posteriors and self._engine_emissions():
            return float(np.sum(_avmap.score(X, lengths, self._engine_model(), threads=self.n_threads))), None
        logprobs, gamma = self._posteriors(X, lengths)
        return float(np.sum(logprobs)), gamma

    def decode(self, X, lengths=None, algorithm=None):
        """(log-probability, state sequence) by Viterbi ("viterbi") or per-frame posterior maxima ("map")."""
        _check_is_fitted(self, "startprob_")
        self._check()
        algorithm = algorithm or self.algorithm
        if algorithm not in DECODER_ALGORITHMS:
            raise ValueError(f"Unknown decoder {algorithm!r}")
        X = _as_frames(X)
        lengths = _as_lengths(X, lengths)
        if algorithm == "viterbi":
            if self._engine_emissions():
                logprob, states = _avmap.viterbi(X, lengths, self._engine_model(), threads=self.n_threads)
            else:
                logprob, states = _avmap.chain_viterbi(self._compute_log_likelihood(X), lengths, self.startprob_, self.transmat_,
                                                       threads=self.n_threads)
            return float(logprob), states.astype(int)
        _, gamma = self._posteriors(X, lengths)
        return float(np.max(gamma, axis=1).sum()), np.argmax(gamma, axis=1)

    def predict(self, X, lengths=None):
        """The most likely state of every sample (by ``algorithm``)."""
        return self.decode(X, lengths)[1]

    def predict_proba(self, X, lengths=None):
        """State posteriors, (n_samples, n_components)."""
        return self.score_samples(X, lengths)[1]

    def sample(self, n_samples=1, random_state=None, currstate=None):
        """(X, state sequence) drawn from the model, as hmmlearn draws them (the same stream for the same seed)."""
        _check_is_fitted(self, "startprob_")
        self._check()
        if random_state is None:
            random_state = self.random_state
        random_state = _check_random_state(random_state)
        transmat_cdf = np.cumsum(self.transmat_, axis=1)
        if currstate is None:
            currstate = (np.cumsum(self.startprob_) > random_state.rand()).argmax()
        states = [currstate]
        X = [self._generate_sample_from_state(currstate, random_state=random_state)]
        for _ in range(n_samples - 1):
            currstate = (transmat_cdf[currstate] > random_state.rand()).argmax()
            states.append(currstate)
            X.append(self._generate_sample_from_state(currstate, random_state=random_state))
        return np.atleast_2d(X), np.array(states, dtype=int)

    def get_stationary_distribution(self):
        """The left eigenvector of ``transmat_`` for its largest eigenvalue, normalised."""
        _check_is_fitted(self, "transmat_")
        eigvals, eigvecs = np.linalg.eig(self.transmat_.T)
        v = np.real_if_close(eigvecs[:, np.argmax(eigvals)])
        return v / v.sum()

    def aic(self, X, lengths=None):
        """Akaike information criterion: −2 log p(X) + 2 × the free parameters."""
        n = sum(self._get_n_fit_scalars_per_param().values())
        return -2 * self.score(X, lengths) + 2 * n

    def bic(self, X, lengths=None):
        """Bayesian information criterion: −2 log p(X) + log(n_samples) × the free parameters."""
        n = sum(self._get_n_fit_scalars_per_param().values())
        return -2 * self.score(X, lengths) + n * np.log(len(_as_frames(X)))

    # avmap's model files ----------------------------------------------------------------------

    def save(self, path):
        """Writes the model in avmap's format (``avmap hmm score --model``, ``hmm fit --init``).

        The file has full or diagonal covariances: "tied" is written as one full
        matrix per state, "spherical" as diagonal variances; :func:`load`
        reads them back as "full" and "diag".
        """
        _check_is_fitted(self, "startprob_")
        self._check()
        _avmap.save_model(str(path), self._engine_model())


class GaussianHMM(_BaseHMM):
    """Hidden Markov model with Gaussian emissions (hmmlearn's ``GaussianHMM``).

    Parameters are hmmlearn 0.3.3's (see the module docstring) plus the
    keyword-only ``n_threads``, ``posterior_threshold``, ``variance_floor``
    and ``hmmlearn_compat``. Attributes after ``fit``: ``startprob_``,
    ``transmat_``, ``means_``, ``covars_`` (full matrices for every covariance
    type, as hmmlearn; the stored form is ``_covars_``: (N,) or (N, d) with
    constant rows spherical, (N, d) diag, (N, d, d) full, (d, d) tied),
    ``n_features`` and ``monitor_``.
    """

    def __init__(self, n_components=1, covariance_type="diag", min_covar=1e-3, startprob_prior=1.0, transmat_prior=1.0,
                 means_prior=0, means_weight=0, covars_prior=1e-2, covars_weight=1, algorithm="viterbi", random_state=None,
                 n_iter=10, tol=1e-2, verbose=False, params="stmc", init_params="stmc", implementation="log", *, n_threads=0,
                 posterior_threshold=0.0, variance_floor=0.0, hmmlearn_compat=False):
        super().__init__(n_components, startprob_prior, transmat_prior, algorithm, random_state, n_iter, tol, verbose, params,
                         init_params, implementation, n_threads, posterior_threshold, variance_floor, hmmlearn_compat)
        self.covariance_type = covariance_type
        self.min_covar = min_covar
        self.means_prior = means_prior
        self.means_weight = means_weight
        self.covars_prior = covars_prior
        self.covars_weight = covars_weight

    @property
    def covars_(self):
        """Covariances as full matrices, (n_components, n_features, n_features), whatever the type."""
        return _fill_covars(self._covars_, self.covariance_type, self.n_components, self._dim())

    @covars_.setter
    def covars_(self, covars):
        covars = np.array(covars, copy=True)
        _validate_covars(covars, self.covariance_type, self.n_components)
        self._covars_ = covars

    def _dim(self):
        if hasattr(self, "n_features"):
            return self.n_features
        if hasattr(self, "means_"):
            return np.asarray(self.means_).shape[1]
        raise ValueError("n_features is not known yet: set means_ or call fit")

    def _get_n_fit_scalars_per_param(self):
        nc, nf = self.n_components, self._dim()
        return {"s": nc - 1, "t": nc * (nc - 1), "m": nc * nf,
                "c": {"spherical": nc, "diag": nc * nf, "full": nc * nf * (nf + 1) // 2, "tied": nf * (nf + 1) // 2}[self.covariance_type]}

    def _init(self, X, lengths=None):
        super()._init(X, lengths)
        if self._needs_init("m", "means_"):
            if self.hmmlearn_compat:
                self.means_ = _sklearn_kmeans(self.n_components, self.random_state).fit(X).cluster_centers_
            else:
                self.means_ = _kmeans(X, self.n_components, _check_random_state(self.random_state))
        if self._needs_init("c", "covars_"):
            cv = np.cov(X.T) + self.min_covar * np.eye(X.shape[1])
            if not cv.shape:
                cv.shape = (1, 1)
            self.covars_ = _distribute_covar(cv, self.covariance_type, self.n_components).copy()

    def _check(self):
        super()._check()
        self.means_ = np.asarray(self.means_)
        if self.means_.ndim != 2 or self.means_.shape[0] != self.n_components:
            raise ValueError("means_ must have shape (n_components, n_features)")
        self.n_features = self.means_.shape[1]
        if not hasattr(self, "_covars_"):
            raise ValueError("covars_ must be set (or 'c' in init_params)")

    def _engine_model(self):
        c, n, d = np.asarray(self._covars_, dtype=np.float64), self.n_components, self._dim()
        t = self.covariance_type
        if t == "full":
            kind, covars = "full", _engine_full(c)
        elif t == "tied":
            kind, covars = "full", _engine_full(np.broadcast_to(c, (n, d, d)))
        elif t == "diag":
            kind, covars = "diag", np.maximum(c, np.finfo(float).tiny)
        else:
            kind, covars = "diag", np.repeat(np.maximum(_spherical_values(c), np.finfo(float).tiny)[:, None], d, axis=1)
        return _avmap.GmmHmm(self.startprob_, self.transmat_, np.ones((n, 1)), self.means_[:, None, :], covars[:, None], kind)

    def _compute_log_likelihood(self, X):
        """log N(x_t; μ_j, Σ_j) of every sample under every state, (n_samples, n_components)."""
        X = _as_frames(X)
        out = np.empty((len(X), self.n_components))
        for j, cv in enumerate(_engine_full(self.covars_)):
            lower = np.linalg.cholesky(cv)
            z = np.linalg.solve(lower, (X - self.means_[j]).T)
            out[:, j] = -0.5 * (X.shape[1] * np.log(2 * np.pi) + 2 * np.log(np.diag(lower)).sum() + (z ** 2).sum(0))
        return out

    def _emission_statistics(self, nobs, start, trans, post, mean, centred):
        post, mean, centred = post[:, 0], mean[:, 0], centred[:, 0]
        stats = {"nobs": nobs, "start": start, "trans": trans, "post": post, "obs": post[:, None] * mean, "mean": mean, "centred": centred}
        # hmmlearn's raw second moments, for subclasses that read them.
        if self.covariance_type in ("full", "tied"):
            stats["obs*obs.T"] = post[:, None, None] * (centred + mean[:, :, None] * mean[:, None, :])
        else:
            stats["obs**2"] = post[:, None] * (centred + mean ** 2)
        return stats

    def _generate_sample_from_state(self, state, random_state):
        return random_state.multivariate_normal(self.means_[state], self.covars_[state])

    def _do_mstep(self, stats):
        # hmmlearn's MAP update (BaseHMM._do_mstep, GaussianHMM._do_mstep).
        super()._do_mstep(stats)
        means_prior, means_weight = self.means_prior, self.means_weight
        denom = stats["post"][:, None]
        if "m" in self.params:
            self.means_ = (means_weight * means_prior + stats["obs"]) / (means_weight + denom)
        if "c" in self.params:
            covars_prior, covars_weight = self.covars_prior, self.covars_weight
            meandiff = self.means_ - means_prior
            # hmmlearn's c_n = w (μ − μ₀)(μ − μ₀)ᵀ + Σγxxᵀ − Σγx μᵀ − μ Σγxᵀ + n μμᵀ, written about the posterior
            # mean x̄: w (μ − μ₀)(μ − μ₀)ᵀ + n S + n (x̄ − μ)(x̄ − μ)ᵀ (the same, without cancellation).
            shift = stats["mean"] - self.means_
            if self.covariance_type in ("spherical", "diag"):
                c_n = means_weight * meandiff ** 2 + denom * (stats["centred"] + shift ** 2)
                c_d = max(covars_weight - 1, 0) + denom
                covars = (covars_prior + c_n) / np.maximum(c_d, 1e-5)
                if self.covariance_type == "spherical":
                    covars = np.tile(covars.mean(1)[:, None], (1, covars.shape[1]))
                self._covars_ = covars
            else:
                c_n = (means_weight * meandiff[:, :, None] * meandiff[:, None, :]
                       + stats["post"][:, None, None] * (stats["centred"] + shift[:, :, None] * shift[:, None, :]))
                cvweight = max(covars_weight - self.n_features, 0)
                if self.covariance_type == "tied":
                    self._covars_ = (covars_prior + c_n.sum(axis=0)) / (cvweight + stats["post"].sum())
                else:
                    self._covars_ = (covars_prior + c_n) / (cvweight + stats["post"][:, None, None])


class GMMHMM(_BaseHMM):
    """Hidden Markov model with Gaussian-mixture emissions (hmmlearn's ``GMMHMM``).

    Parameters are hmmlearn 0.3.3's, with its defaults (``covars_prior`` and
    ``covars_weight`` ``None``: the per-type values hmmlearn chooses), plus the
    keyword-only ``n_threads``, ``posterior_threshold``, ``variance_floor``
    and ``hmmlearn_compat``. Attributes: ``weights_`` (N, M), ``means_``
    (N, M, d), ``covars_`` ((N, M) spherical, (N, M, d) diag, (N, M, d, d)
    full, (N, d, d) tied). The covariance update is centred on the updated
    means (the maximum-likelihood update; with ``hmmlearn_compat=True`` on the
    old ones, as hmmlearn 0.3.3), see the module docstring.
    """

    def __init__(self, n_components=1, n_mix=1, min_covar=1e-3, startprob_prior=1.0, transmat_prior=1.0, weights_prior=1.0,
                 means_prior=0.0, means_weight=0.0, covars_prior=None, covars_weight=None, algorithm="viterbi", covariance_type="diag",
                 random_state=None, n_iter=10, tol=1e-2, verbose=False, params="stmcw", init_params="stmcw", implementation="log", *,
                 n_threads=0, posterior_threshold=0.0, variance_floor=0.0, hmmlearn_compat=False):
        super().__init__(n_components, startprob_prior, transmat_prior, algorithm, random_state, n_iter, tol, verbose, params,
                         init_params, implementation, n_threads, posterior_threshold, variance_floor, hmmlearn_compat)
        self.covariance_type = covariance_type
        self.min_covar = min_covar
        self.n_mix = n_mix
        self.weights_prior = weights_prior
        self.means_prior = means_prior
        self.means_weight = means_weight
        self.covars_prior = covars_prior
        self.covars_weight = covars_weight

    @property
    def covars_(self):
        """The covariances as stored (hmmlearn's GMMHMM has no expanded form)."""
        return self._covars_

    @covars_.setter
    def covars_(self, covars):
        self._covars_ = np.array(covars, dtype=np.float64, copy=True)

    def _dim(self):
        if hasattr(self, "n_features"):
            return self.n_features
        if hasattr(self, "means_"):
            return np.asarray(self.means_).shape[2]
        raise ValueError("n_features is not known yet: set means_ or call fit")

    def _get_n_fit_scalars_per_param(self):
        nc, nf, nm = self.n_components, self._dim(), self.n_mix
        return {"s": nc - 1, "t": nc * (nc - 1), "m": nc * nm * nf,
                "c": {"spherical": nc * nm, "diag": nc * nm * nf, "full": nc * nm * nf * (nf + 1) // 2,
                      "tied": nc * nf * (nf + 1) // 2}[self.covariance_type],
                "w": (nm - 1) if self.hmmlearn_compat else nc * (nm - 1)}

    def _priors(self):
        """hmmlearn's defaults and shapes for the priors (without changing the parameters the user set)."""
        n, m, d, t = self.n_components, self.n_mix, self._dim(), self.covariance_type
        default_prior = {"full": 0.0, "tied": 0.0, "diag": -1.5, "spherical": -(m + 2.0) / 2.0}[t]
        default_weight = {"full": -(1.0 + d + 1.0), "tied": -(m + d + 1.0), "diag": 0.0, "spherical": 0.0}[t]
        covars_prior = default_prior if self.covars_prior is None else self.covars_prior
        covars_weight = default_weight if self.covars_weight is None else self.covars_weight
        shapes = {"full": ((n, m, d, d), (n, m)), "tied": ((n, d, d), (n,)), "diag": ((n, m, d), (n, m, d)), "spherical": ((n, m), (n, m))}[t]
        return (np.broadcast_to(self.weights_prior, (n, m)).astype(float), np.broadcast_to(self.means_prior, (n, m, d)).astype(float),
                np.broadcast_to(self.means_weight, (n, m)).astype(float), np.broadcast_to(covars_prior, shapes[0]).astype(float),
                np.broadcast_to(covars_weight, shapes[1]).astype(float))

    def _init(self, X, lengths=None):
        super()._init(X, lengths)
        n, m, d = self.n_components, self.n_mix, self.n_features
        cv = np.atleast_2d(np.cov(X.T)) + self.min_covar * np.eye(d)
        if self._needs_init("w", "weights_"):
            self.weights_ = np.full((n, m), 1.0 / m)
        if self._needs_init("m", "means_"):
            self.means_ = self._initial_means(X, cv)
        if self._needs_init("c", "covars_"):
            self._covars_ = {"spherical": lambda: np.full((n, m), cv.mean()), "diag": lambda: np.tile(np.diag(cv), (n, m, 1)),
                             "full": lambda: np.tile(cv, (n, m, 1, 1)), "tied": lambda: np.tile(cv, (n, 1, 1))}[self.covariance_type]()

    def _initial_means(self, X, cv):
        """k-means over the states, then k-means within each state's cluster (a state with fewer samples than
        mixtures draws its means around the centroid), as hmmlearn does."""
        n, m = self.n_components, self.n_mix
        if self.hmmlearn_compat:
            labels_and_centres = _sklearn_kmeans(n, self.random_state).fit(X)
            labels, centres = labels_and_centres.labels_, labels_and_centres.cluster_centers_
            means = []
            for j in range(n):
                members = X[labels == j]
                if len(members) >= m:
                    means.append(_sklearn_kmeans(m, self.random_state).fit(members).cluster_centers_)
                else:  # hmmlearn draws these from NumPy's global random state
                    means.append(np.random.multivariate_normal(centres.mean(0), cov=cv, size=m))
            return np.stack(means)
        rng = _check_random_state(self.random_state)
        centres = _kmeans(X, n, rng)
        labels = ((X[:, None, :] - centres[None]) ** 2).sum(2).argmin(1)
        means = []
        for j in range(n):
            members = X[labels == j]
            means.append(_kmeans(members, m, rng) if len(members) >= m else rng.multivariate_normal(centres.mean(0), cv, size=m))
        return np.stack(means)

    def _check(self):
        super()._check()
        n, m = self.n_components, self.n_mix
        self.means_ = np.asarray(self.means_, dtype=np.float64)
        if self.means_.ndim != 3 or self.means_.shape[:2] != (n, m):
            raise ValueError(f"means_ must have shape (n_components, n_mix, n_features), actual shape: {self.means_.shape}")
        if not hasattr(self, "n_features"):
            self.n_features = self.means_.shape[2]
        d = self.n_features
        if self.means_.shape[2] != d:
            raise ValueError(f"means_ must have shape (n_components, n_mix, n_features), actual shape: {self.means_.shape}")
        self.weights_ = np.asarray(self.weights_, dtype=np.float64)
        if self.weights_.shape != (n, m):
            raise ValueError(f"weights_ must have shape (n_components, n_mix), actual shape: {self.weights_.shape}")
        self._check_sum_1("weights_")
        if not hasattr(self, "_covars_"):
            raise ValueError("covars_ must be set (or 'c' in init_params)")
        c, t = np.asarray(self._covars_, dtype=np.float64), self.covariance_type
        shape = {"spherical": (n, m), "tied": (n, d, d), "diag": (n, m, d), "full": (n, m, d, d)}[t]
        if c.shape != shape:
            raise ValueError(f"{t!r} mixture covars must have shape {shape}, actual shape: {c.shape}")
        if t in ("spherical", "diag"):
            if np.any(c < 0):
                raise ValueError(f"{t!r} mixture covars must be non-negative")
            if np.any(c == 0):
                _log.warning("Degenerate mixture covariance")
        else:
            for index in np.ndindex(c.shape[:-2]):
                where = f"state #{index[0]}" + (f", mixture #{index[1]}" if len(index) > 1 else "")
                covar = c[index]
                if not np.allclose(covar, covar.T):
                    raise ValueError(f"Covariance of {where} is not symmetric")
                smallest = np.linalg.eigvalsh(covar).min()
                if smallest < 0:
                    raise ValueError(f"Covariance of {where} is not positive definite")
                if smallest == 0:
                    _log.warning(f"Covariance of {where} has a null eigenvalue.")

    def _engine_model(self):
        c, n, m, d = np.asarray(self._covars_, dtype=np.float64), self.n_components, self.n_mix, self._dim()
        t = self.covariance_type
        if t == "full":
            kind, covars = "full", _engine_full(c)
        elif t == "tied":
            kind, covars = "full", _engine_full(np.broadcast_to(c[:, None], (n, m, d, d)))
        elif t == "diag":
            kind, covars = "diag", np.maximum(c, np.finfo(float).tiny)
        else:
            kind, covars = "diag", np.repeat(np.maximum(c, np.finfo(float).tiny)[:, :, None], d, axis=2)
        return _avmap.GmmHmm(self.startprob_, self.transmat_, self.weights_, self.means_, covars, kind)

    def _compute_log_likelihood(self, X):
        """log Σ_m c_jm N(x_t; μ_jm, Σ_jm) of every sample under every state, (n_samples, n_components)."""
        X = _as_frames(X)
        d = X.shape[1]
        out = np.empty((len(X), self.n_components))
        for j in range(self.n_components):
            parts = []
            for k in range(self.n_mix):
                lower = np.linalg.cholesky(_engine_full(self._component_covariance(j, k)))
                z = np.linalg.solve(lower, (X - self.means_[j, k]).T)
                with np.errstate(divide="ignore"):
                    parts.append(np.log(self.weights_[j, k]) - 0.5 * (d * np.log(2 * np.pi) + 2 * np.log(np.diag(lower)).sum() + (z ** 2).sum(0)))
            parts = np.array(parts)
            top = parts.max(0)
            out[:, j] = top + np.log(np.exp(parts - top).sum(0))
        return out

    def _statistics_from_posteriors(self, X, gamma):
        raise NotImplementedError("GMMHMM with its own _compute_log_likelihood: the mixture posteriors are the engine's; "
                                  "override the emissions of a GaussianHMM instead")

    def _emission_statistics(self, nobs, start, trans, post, mean, centred):
        return {"nobs": nobs, "start": start, "trans": trans, "post_mix_sum": post, "post_sum": post.sum(1), "mean": mean, "centred": centred}

    def _do_mstep(self, stats):
        # hmmlearn's GMMHMM._do_mstep, on the centred statistics.
        super()._do_mstep(stats)
        d = self.n_features
        weights_prior, means_prior, means_weight, covars_prior, covars_weight = self._priors()
        n_k = stats["post_mix_sum"]
        old_means = self.means_
        if "w" in self.params:
            alphas_minus_one = weights_prior - 1
            self.weights_ = (n_k + alphas_minus_one) / (stats["post_sum"] + alphas_minus_one.sum(axis=1))[:, None]
        if "m" in self.params:
            m_n = means_weight[:, :, None] * means_prior + n_k[:, :, None] * stats["mean"]
            m_d = n_k + means_weight
            m_d[(self.weights_ == 0) & (m_n == 0).all(axis=-1)] = 1
            self.means_ = m_n / m_d[:, :, None]
        if "c" in self.params:
            # Σ_t γ (x − μ)(x − μ)ᵀ = n S + n (x̄ − μ)(x̄ − μ)ᵀ about μ: the updated means (the ML update), or with
            # hmmlearn_compat the means of the E-step, as hmmlearn 0.3.3 centres its statistics.
            shift = stats["mean"] - (old_means if self.hmmlearn_compat else self.means_)
            centred_means = self.means_ - means_prior
            t = self.covariance_type
            if t in ("full", "tied"):
                scatter = n_k[:, :, None, None] * (stats["centred"] + shift[:, :, :, None] * shift[:, :, None, :])
                prior_scatter = means_weight[:, :, None, None] * centred_means[:, :, :, None] * centred_means[:, :, None, :]
                if t == "full":
                    c_n = np.transpose(covars_prior, (0, 1, 3, 2)) + prior_scatter + scatter
                    c_d = (n_k + 1 + covars_weight + d + 1)[:, :, None, None]
                else:
                    c_n = np.transpose(covars_prior, (0, 2, 1)) + prior_scatter.sum(1) + scatter.sum(1)
                    c_d = (stats["post_sum"] + self.n_mix + covars_weight + d + 1)[:, None, None]
            elif t == "diag":
                scatter = n_k[:, :, None] * (stats["centred"] + shift ** 2)
                c_n = means_weight[:, :, None] * centred_means ** 2 + 2 * covars_weight + scatter
                c_d = n_k[:, :, None] + 1 + 2 * (covars_prior + 1)
            else:
                scatter = n_k * (stats["centred"].sum(2) + (shift ** 2).sum(2))
                c_n = means_weight * (centred_means ** 2).sum(2) + 2 * covars_weight + scatter
                c_d = d * (n_k + 1) + 2 * (covars_prior + 1)
            self._covars_ = c_n / c_d

    def _component_covariance(self, state, mix):
        c, t, d = self._covars_, self.covariance_type, self.n_features
        if t == "full":
            return c[state, mix]
        if t == "tied":
            return c[state]
        if t == "diag":
            return np.diag(c[state, mix])
        return c[state, mix] * np.eye(d)

    def _generate_sample_from_state(self, state, random_state):
        mix = random_state.choice(self.n_mix, p=self.weights_[state])
        return random_state.multivariate_normal(self.means_[state, mix], self._component_covariance(state, mix))


# The emission hooks that are the engine's own: a subclass that overrides _compute_log_likelihood gets the
# chain path (its emissions, the engine's forward-backward and Viterbi).
_ENGINE_EMISSIONS = (GaussianHMM._compute_log_likelihood, GMMHMM._compute_log_likelihood)


def load(path, **kwargs):
    """The model of an avmap model file: a GaussianHMM (one mixture per state) or a GMMHMM.

    ``kwargs`` go to the constructor; the model continues from the file's
    parameters (``init_params=""``).
    """
    startprob, transmat, weights, means, covars, kind = _avmap.load_model(str(path)).parameters()
    n, m = weights.shape
    if m == 1:
        model = GaussianHMM(n_components=n, covariance_type=kind, init_params="", **kwargs)
        model.startprob_, model.transmat_, model.means_ = startprob, transmat, means[:, 0]
        model.n_features = means.shape[2]
        model.covars_ = covars[:, 0]
    else:
        model = GMMHMM(n_components=n, n_mix=m, covariance_type=kind, init_params="", **kwargs)
        model.startprob_, model.transmat_, model.weights_, model.means_ = startprob, transmat, weights, means
        model.n_features = means.shape[2]
        model.covars_ = covars
    return model
