"""The part of avmap.hmm's models that hmmlearn keeps in hmmlearn.base: the
template-method base class (fit, score, decode, predict, sample, the
convergence monitor, the chain's M-step and the checks) that GaussianHMM and
GMMHMM (hmm.py) fill in with their emissions."""

import logging
import sys
from collections import deque

import numpy as np

from . import _avmap
from ._checks import count, number, real_array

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
        return getattr(type(self)._compute_log_likelihood, "_avmap_engine", False)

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


def _engine_emissions(method):
    """Marks an emission hook as the engine's own: a subclass that overrides _compute_log_likelihood gets the
    chain path (its emissions, the engine's forward-backward and Viterbi)."""
    method._avmap_engine = True
    return method
