"""Gaussian hidden Markov models with hmmlearn's API, on avmap's engine.

``avmap.hmm.GaussianHMM`` takes hmmlearn 0.3's constructor parameters and
methods and fits the same model: the E-step (emission densities,
forward-backward, expected counts) runs in avmap's C++ engine on its
threads, the M-step is hmmlearn's MAP update with its priors and defaults.
Code written for ``hmmlearn.hmm.GaussianHMM`` runs after changing its import.

Differences from hmmlearn, all deliberate:

* means are initialised by avmap's own k-means++ (seeded by
  ``random_state``), not scikit-learn's ``KMeans``; from the same initial
  parameters (``init_params=""`` with the parameters set) the fits agree;
* ``implementation`` is accepted and ignored: avmap's scaled
  forward-backward (with a log-domain fallback) is used either way;
* extras: ``n_threads`` (0: all cores), ``posterior_threshold`` (posteriors
  at most this are left out of the mean and covariance statistics; 0 keeps
  all, as hmmlearn), ``variance_floor`` (every variance at least this
  fraction of the data's variance along its dimension after each M-step;
  0: off, as hmmlearn), ``save(path)`` and :func:`load`.
"""

import sys
from collections import deque

import numpy as np

from . import _avmap
from ._checks import count, number, real_array

__all__ = ["GaussianHMM", "GMMHMM", "ConvergenceMonitor", "load"]

COVARIANCE_TYPES = frozenset(("spherical", "diag", "full", "tied"))
DECODER_ALGORITHMS = frozenset(("viterbi", "map"))


class ConvergenceMonitor:
    """hmmlearn's monitor: ``history`` (log-likelihoods), ``iter``, ``converged``.

    EM has converged when ``n_iter`` iterations are done or the gain between
    the last two log-likelihoods is below ``tol``.
    """

    _template = "{iter:>10d} {logprob:>16.4f} {delta:>+16.4f}"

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

    def report(self, logprob):
        if self.verbose:
            delta = logprob - self.history[-1] if self.history else np.nan
            print(self._template.format(iter=self.iter + 1, logprob=logprob, delta=delta), file=sys.stderr)
        self.history.append(logprob)
        self.iter += 1

    @property
    def converged(self):
        return self.iter == self.n_iter or (len(self.history) >= 2 and self.history[-1] - self.history[-2] < self.tol)


def _check_random_state(seed):
    if seed is None or seed is np.random:
        return np.random.mtrand._rand
    if isinstance(seed, (int, np.integer)):
        return np.random.RandomState(seed)
    if isinstance(seed, np.random.RandomState):
        return seed
    raise ValueError(f"{seed!r} cannot be used to seed a numpy.random.RandomState instance")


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
        raise ValueError(f"lengths sum to {sum(lengths)}, but X has {len(X)} samples")
    return lengths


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
    """k-means++ seeding (Arthur & Vassilvitskii 2007) and Lloyd iterations: the initial means."""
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


class GaussianHMM:
    """Hidden Markov model with Gaussian emissions (hmmlearn's ``GaussianHMM``).

    Parameters are hmmlearn 0.3's (see the module docstring for what
    differs) plus ``n_threads``, ``posterior_threshold`` and
    ``variance_floor``. Attributes after ``fit``: ``startprob_``,
    ``transmat_``, ``means_``, ``covars_`` (full matrices for every
    covariance type, as hmmlearn; the stored form is ``_covars_``: (N,)
    spherical, (N, d) diag, (N, d, d) full, (d, d) tied), ``n_features``
    and ``monitor_``.
    """

    def __init__(self, n_components=1, covariance_type="diag", min_covar=1e-3,
                 startprob_prior=1.0, transmat_prior=1.0, means_prior=0, means_weight=0,
                 covars_prior=1e-2, covars_weight=1, algorithm="viterbi", random_state=None,
                 n_iter=10, tol=1e-2, verbose=False, params="stmc", init_params="stmc",
                 implementation="log", *, n_threads=0, posterior_threshold=0.0, variance_floor=0.0):
        self.n_components = n_components
        self.covariance_type = covariance_type
        self.min_covar = min_covar
        self.startprob_prior = startprob_prior
        self.transmat_prior = transmat_prior
        self.means_prior = means_prior
        self.means_weight = means_weight
        self.covars_prior = covars_prior
        self.covars_weight = covars_weight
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
        self.monitor_ = ConvergenceMonitor(tol, n_iter, verbose)

    def __repr__(self):
        return f"{type(self).__name__}(n_components={self.n_components}, covariance_type={self.covariance_type!r})"

    # Parameters ----------------------------------------------------------

    @property
    def covars_(self):
        """Covariances as full matrices, (n_components, n_features, n_features), whatever the type."""
        c, n, d = self._covars_, self.n_components, self._dim()
        if self.covariance_type == "full":
            return c
        if self.covariance_type == "diag":
            return np.array([np.diag(v) for v in c])
        if self.covariance_type == "tied":
            return np.tile(c, (n, 1, 1))
        return np.eye(d)[None, :, :] * c[:, None, None]

    @covars_.setter
    def covars_(self, covars):
        covars = np.array(covars, dtype=np.float64, copy=True)
        self._validate_covars(covars)
        self._covars_ = covars

    def _dim(self):
        if hasattr(self, "n_features"):
            return self.n_features
        if hasattr(self, "means_"):
            return np.asarray(self.means_).shape[1]
        raise ValueError("n_features is not known yet: set means_ or call fit")

    def _validate_covars(self, c):
        t, n = self.covariance_type, self.n_components
        if t == "spherical":
            if c.shape != (n,):
                raise ValueError("'spherical' covars have length n_components")
            if np.any(c <= 0):
                raise ValueError("'spherical' covars must be positive")
        elif t == "diag":
            if c.ndim != 2 or c.shape[0] != n:
                raise ValueError("'diag' covars must have shape (n_components, n_dim)")
            if np.any(c <= 0):
                raise ValueError("'diag' covars must be positive")
        elif t == "full":
            if c.ndim != 3 or c.shape[0] != n or c.shape[1] != c.shape[2]:
                raise ValueError("'full' covars must have shape (n_components, n_dim, n_dim)")
            for i, cv in enumerate(c):
                if not np.allclose(cv, cv.T) or np.any(np.linalg.eigvalsh(cv) <= 0):
                    raise ValueError(f"component {i} of 'full' covars must be symmetric, positive-definite")
        elif t == "tied":
            if c.ndim != 2 or c.shape[0] != c.shape[1]:
                raise ValueError("'tied' covars must have shape (n_dim, n_dim)")
            if not np.allclose(c, c.T) or np.any(np.linalg.eigvalsh(c) <= 0):
                raise ValueError("'tied' covars must be symmetric, positive-definite")
        else:
            raise ValueError(f"covariance_type must be one of {sorted(COVARIANCE_TYPES)}, got {t!r}")

    def _engine_covars(self):
        """The covariances in the engine's two forms: ('full', N×d×d) or ('diag', N×d)."""
        c, n, d = self._covars_, self.n_components, self._dim()
        if self.covariance_type == "full":
            return "full", c
        if self.covariance_type == "tied":
            return "full", np.broadcast_to(c, (n, d, d))
        if self.covariance_type == "diag":
            return "diag", c
        return "diag", np.repeat(c[:, None], d, axis=1)

    def _model_args(self):
        kind, covars = self._engine_covars()
        return dict(startprob=self.startprob_, transmat=self.transmat_, weights=np.ones((self.n_components, 1)),
                    means=self.means_[:, None, :], covars=covars[:, None], covariance=kind)

    n_mix = 1  # the engine's mixtures per state

    def _get_n_fit_scalars_per_param(self):
        n, d = self.n_components, self._dim()
        return {
            "s": n - 1,
            "t": n * (n - 1),
            "m": n * d,
            "c": {"spherical": n, "diag": n * d, "full": n * d * (d + 1) // 2, "tied": d * (d + 1) // 2}[self.covariance_type],
        }

    def _check_is_fitted(self):
        if not hasattr(self, "startprob_"):
            raise ValueError(f"This {type(self).__name__} instance is not fitted yet; call 'fit' first")

    def _check_chain(self):
        """The covariance type, startprob_ and transmat_ (both models)."""
        if self.covariance_type not in COVARIANCE_TYPES:
            raise ValueError(f"covariance_type must be one of {sorted(COVARIANCE_TYPES)}, got {self.covariance_type!r}")
        self.startprob_ = np.asarray(self.startprob_, dtype=np.float64)
        if len(self.startprob_) != self.n_components:
            raise ValueError("startprob_ must have length n_components")
        if not np.allclose(self.startprob_.sum(), 1.0):
            raise ValueError(f"startprob_ must sum to 1.0 (got {self.startprob_.sum():.4f})")
        self.transmat_ = np.asarray(self.transmat_, dtype=np.float64)
        if self.transmat_.shape != (self.n_components, self.n_components):
            raise ValueError("transmat_ must have shape (n_components, n_components)")
        if not np.allclose(self.transmat_.sum(axis=1), 1.0):
            raise ValueError(f"rows of transmat_ must sum to 1.0 (got {self.transmat_.sum(axis=1)})")

    def _check(self):
        self._check_chain()
        self.means_ = np.asarray(self.means_, dtype=np.float64)
        if self.means_.ndim != 2 or self.means_.shape[0] != self.n_components:
            raise ValueError("means_ must have shape (n_components, n_features)")
        self.n_features = self.means_.shape[1]
        if not hasattr(self, "_covars_"):
            raise ValueError("covars_ must be set (or 'c' in init_params)")
        self._validate_covars(self._covars_)

    # Fitting -------------------------------------------------------------

    def _needs_init(self, code, name):
        return code in self.init_params or not hasattr(self, name)

    def _init_chain(self, X):
        """Checks X against the model and initialises startprob_ and transmat_ (both models), as hmmlearn."""
        n = self.n_components
        if self.covariance_type not in COVARIANCE_TYPES:
            raise ValueError(f"covariance_type must be one of {sorted(COVARIANCE_TYPES)}, got {self.covariance_type!r}")
        if hasattr(self, "n_features") and self.n_features != X.shape[1]:
            raise ValueError(f"Unexpected number of dimensions, got {X.shape[1]} but expected {self.n_features}")
        self.n_features = X.shape[1]
        if self._needs_init("s", "startprob_"):
            self.startprob_ = np.full(n, 1.0 / n)
        if self._needs_init("t", "transmat_"):
            self.transmat_ = np.full((n, n), 1.0 / n)

    def _init(self, X):
        n = self.n_components
        self._init_chain(X)
        if self._needs_init("m", "means_"):
            if len(X) < n:
                raise ValueError(f"n_components={n} states need at least {n} samples, got {len(X)}")
            self.means_ = _kmeans(X, n, _check_random_state(self.random_state))
        if self._needs_init("c", "covars_"):
            cv = np.atleast_2d(np.cov(X.T)) + self.min_covar * np.eye(X.shape[1])
            self._covars_ = {
                "spherical": lambda: np.full(n, cv.mean()),
                "diag": lambda: np.tile(np.diag(cv), (n, 1)),
                "full": lambda: np.tile(cv, (n, 1, 1)),
                "tied": lambda: cv.copy(),
            }[self.covariance_type]()

    def _do_estep(self, X, lengths):
        # The engine's E-step: counts, and per state the occupancy n, the posterior mean x̄ and the
        # covariance S about it (two-pass, on the engine's threads). hmmlearn's raw sums are
        # obs = n x̄ and obs·obsᵀ = n (S + x̄ x̄ᵀ); the M-step below uses them in the centred form.
        logprobs, start, trans, post, mean, second = self._trainer.e_step(**self._model_args())
        post, mean, second = post[:, 0], mean[:, 0], second[:, 0]
        stats = {"nobs": len(lengths), "start": start, "trans": trans, "post": post, "obs": post[:, None] * mean,
                 "mean": mean, "centred": second}
        return stats, float(np.sum(logprobs))

    def _do_mstep_chain(self, stats):
        # hmmlearn's BaseHMM._do_mstep: Dirichlet MAP of the start and transition probabilities.
        if "s" in self.params:
            startprob = np.maximum(self.startprob_prior - 1 + stats["start"], 0)
            self.startprob_ = np.where(self.startprob_ == 0, 0, startprob)
            _normalize(self.startprob_)
        if "t" in self.params:
            transmat = np.maximum(self.transmat_prior - 1 + stats["trans"], 0)
            self.transmat_ = np.where(self.transmat_ == 0, 0, transmat)
            _normalize(self.transmat_, axis=1)

    def _do_mstep(self, stats):
        # hmmlearn's MAP update (BaseHMM._do_mstep, GaussianHMM._do_mstep).
        self._do_mstep_chain(stats)
        means_prior, means_weight = self.means_prior, self.means_weight
        if "m" in self.params or "c" in self.params:
            denom = stats["post"][:, None]
        if "m" in self.params:
            self.means_ = (means_weight * means_prior + stats["obs"]) / (means_weight + denom)
        if "c" in self.params:
            covars_prior, covars_weight = self.covars_prior, self.covars_weight
            meandiff = self.means_ - means_prior
            # hmmlearn's c_n = w (μ − μ₀)(μ − μ₀)ᵀ + Σγxxᵀ − Σγx μᵀ − μ Σγxᵀ + n μμᵀ, written about the
            # posterior mean x̄: w (μ − μ₀)(μ − μ₀)ᵀ + n S + n (x̄ − μ)(x̄ − μ)ᵀ (the same, without cancellation).
            shift = stats["mean"] - self.means_
            if self.covariance_type in ("spherical", "diag"):
                c_n = means_weight * meandiff ** 2 + denom * (stats["centred"] + shift ** 2)
                c_d = max(covars_weight - 1, 0) + denom
                covars = (covars_prior + c_n) / np.maximum(c_d, 1e-5)
                self._covars_ = covars.mean(1) if self.covariance_type == "spherical" else covars
            else:
                d = self.n_features
                c_n = (means_weight * meandiff[:, :, None] * meandiff[:, None, :]
                       + stats["post"][:, None, None] * (stats["centred"] + shift[:, :, None] * shift[:, None, :]))
                cvweight = max(covars_weight - d, 0)
                if self.covariance_type == "tied":
                    self._covars_ = (covars_prior + c_n.sum(axis=0)) / (cvweight + stats["post"].sum())
                else:
                    self._covars_ = (covars_prior + c_n) / (cvweight + stats["post"][:, None, None])
            if self.variance_floor > 0:
                self._floor_variances()

    def _floor_variances(self):
        # Every stored form (GaussianHMM's and GMMHMM's): diagonals last, matrices in the last two axes.
        floor = self.variance_floor * self._data_variance
        c = self._covars_
        if self.covariance_type == "diag":
            np.maximum(c, floor, out=c)
        elif self.covariance_type == "spherical":
            np.maximum(c, floor.mean(), out=c)
        else:
            i = np.arange(c.shape[-1])
            c[..., i, i] = np.maximum(c[..., i, i], floor)

    def _check_settings(self, X):
        """The numeric settings, before anything of their size is allocated."""
        n = count(self.n_components, "n_components")
        m = count(self.n_mix, "n_mix")
        if n * m > len(X):
            raise ValueError(f"n_components={n} × n_mix={m} components for {len(X)} samples (at most one per sample)")
        count(self.n_iter, "n_iter", 0)
        if not isinstance(self.tol, (int, float, np.floating, np.integer)) or np.isnan(self.tol):
            raise ValueError(f"tol: {self.tol!r} must be a number (-inf: never stop early)")
        number(self.min_covar, "min_covar", 0.0)
        number(self.variance_floor, "variance_floor", 0.0)
        number(self.posterior_threshold, "posterior_threshold", 0.0, 1.0)
        count(self.n_threads, "n_threads", 0, _avmap.max_threads())

    def fit(self, X, lengths=None):
        """Estimate the parameters by EM (after initialising those in ``init_params``). Returns self."""
        X = _as_frames(X)
        lengths = _as_lengths(X, lengths)
        self._check_settings(X)
        self._init(X)
        self._check()
        self._data_variance = X.var(0)
        self.monitor_._reset()
        if self.n_iter > 0:
            # The engine's E-step with its buffers kept between iterations.
            self._trainer = _avmap.Trainer(X, lengths, posterior_threshold=self.posterior_threshold, threads=self.n_threads,
                                           **self._model_args())
        try:
            for _ in range(self.n_iter):
                stats, logprob = self._do_estep(X, lengths)
                self._do_mstep(stats)
                self.monitor_.report(logprob)
                if self.monitor_.converged:
                    break
        finally:
            self._trainer = None
        return self

    # Inference -----------------------------------------------------------

    def score(self, X, lengths=None):
        """log p(X | model), summed over the sequences."""
        return self._score(X, lengths, False)[0]

    def score_samples(self, X, lengths=None):
        """(log p(X | model), state posteriors (n_samples, n_components))."""
        return self._score(X, lengths, True)

    def _score(self, X, lengths, posteriors):
        self._check_is_fitted()
        self._check()
        X = _as_frames(X)
        lengths = _as_lengths(X, lengths)
        if not posteriors:
            return float(np.sum(_avmap.score(X, lengths, threads=self.n_threads, **self._model_args()))), None
        logprobs, gamma = _avmap.posteriors(X, lengths, threads=self.n_threads, **self._model_args())
        return float(np.sum(logprobs)), gamma.reshape(len(X), self.n_components, -1).sum(2)

    def decode(self, X, lengths=None, algorithm=None):
        """(log-probability, state sequence) by Viterbi ("viterbi") or per-frame posterior maxima ("map")."""
        self._check_is_fitted()
        self._check()
        algorithm = algorithm or self.algorithm
        if algorithm not in DECODER_ALGORITHMS:
            raise ValueError(f"Unknown decoder {algorithm!r}")
        X = _as_frames(X)
        lengths = _as_lengths(X, lengths)
        if algorithm == "viterbi":
            logprob, states = _avmap.viterbi(X, lengths, threads=self.n_threads, **self._model_args())
            return float(logprob), states.astype(int)
        _, gamma = self._score(X, lengths, True)
        return float(np.max(gamma, axis=1).sum()), np.argmax(gamma, axis=1)

    def predict(self, X, lengths=None):
        """The most likely state of every sample (by ``algorithm``)."""
        return self.decode(X, lengths)[1]

    def predict_proba(self, X, lengths=None):
        """State posteriors, (n_samples, n_components)."""
        return self.score_samples(X, lengths)[1]

    def sample(self, n_samples=1, random_state=None, currstate=None):
        """(X, state sequence) drawn from the model, as hmmlearn draws them (the same stream for the same seed)."""
        self._check_is_fitted()
        self._check()
        rng = _check_random_state(self.random_state if random_state is None else random_state)
        draw = self._sampler(rng)
        transmat_cdf = np.cumsum(self.transmat_, axis=1)
        if currstate is None:
            currstate = (np.cumsum(self.startprob_) > rng.rand()).argmax()
        states, X = [currstate], [draw(currstate)]
        for _ in range(n_samples - 1):
            currstate = (transmat_cdf[currstate] > rng.rand()).argmax()
            states.append(currstate)
            X.append(draw(currstate))
        return np.atleast_2d(X), np.array(states, dtype=int)

    def _sampler(self, rng):
        """draw(state): one sample of that state's emission."""
        covars = self.covars_
        return lambda state: rng.multivariate_normal(self.means_[state], covars[state])

    def get_stationary_distribution(self):
        """The left eigenvector of ``transmat_`` for its largest eigenvalue, normalised."""
        self._check_is_fitted()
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

    # avmap's model files ---------------------------------------------------

    def save(self, path):
        """Writes the model in avmap's format (``avmap hmm score --model``, ``hmm fit --init``).

        The file has full or diagonal covariances: "tied" is written as one full
        matrix per state, "spherical" as diagonal variances; :func:`load`
        reads them back as "full" and "diag".
        """
        self._check_is_fitted()
        self._check()
        _avmap.save_model(str(path), **self._model_args())


class GMMHMM(GaussianHMM):
    """Hidden Markov model with Gaussian-mixture emissions (hmmlearn's ``GMMHMM``).

    Parameters are hmmlearn 0.3's, with its defaults (``covars_prior`` and
    ``covars_weight`` ``None``: the per-type values hmmlearn chooses), plus
    ``n_threads``, ``posterior_threshold`` and ``variance_floor``.
    Attributes: ``weights_`` (N, M), ``means_`` (N, M, d), ``covars_``
    ((N, M) spherical, (N, M, d) diag, (N, M, d, d) full, (N, d, d) tied).

    Where avmap differs from hmmlearn 0.3.3: hmmlearn accumulates the
    covariance statistics about the means *before* the M-step, so that its
    update is Σ = Σ_ML + Δμ Δμᵀ (Δμ the change of the mean in that
    iteration); avmap centres them on the updated means, as its GaussianHMM,
    its C++ engine and HTK do. With the default priors (and full, diag or
    tied covariances) avmap's GMMHMM is the maximum-likelihood update, the
    same as ``avmap hmm fit``. The free-parameter count of ``aic``/``bic``
    counts N·(M − 1) mixture weights (hmmlearn: M − 1).
    """

    def __init__(self, n_components=1, n_mix=1, min_covar=1e-3, startprob_prior=1.0, transmat_prior=1.0,
                 weights_prior=1.0, means_prior=0.0, means_weight=0.0, covars_prior=None, covars_weight=None,
                 algorithm="viterbi", covariance_type="diag", random_state=None, n_iter=10, tol=1e-2, verbose=False,
                 params="stmcw", init_params="stmcw", implementation="log", *, n_threads=0, posterior_threshold=0.0,
                 variance_floor=0.0):
        super().__init__(n_components=n_components, covariance_type=covariance_type, min_covar=min_covar,
                         startprob_prior=startprob_prior, transmat_prior=transmat_prior, means_prior=means_prior,
                         means_weight=means_weight, covars_prior=covars_prior, covars_weight=covars_weight,
                         algorithm=algorithm, random_state=random_state, n_iter=n_iter, tol=tol, verbose=verbose,
                         params=params, init_params=init_params, implementation=implementation, n_threads=n_threads,
                         posterior_threshold=posterior_threshold, variance_floor=variance_floor)
        self.n_mix = n_mix
        self.weights_prior = weights_prior

    def __repr__(self):
        return f"{type(self).__name__}(n_components={self.n_components}, n_mix={self.n_mix}, covariance_type={self.covariance_type!r})"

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

    def _priors(self):
        """hmmlearn's defaults and shapes for the priors (without changing the parameters the user set)."""
        n, m, d, t = self.n_components, self.n_mix, self._dim(), self.covariance_type
        default_prior = {"full": 0.0, "tied": 0.0, "diag": -1.5, "spherical": -(m + 2.0) / 2.0}[t]
        default_weight = {"full": -(1.0 + d + 1.0), "tied": -(m + d + 1.0), "diag": 0.0, "spherical": 0.0}[t]
        covars_prior = default_prior if self.covars_prior is None else self.covars_prior
        covars_weight = default_weight if self.covars_weight is None else self.covars_weight
        shapes = {"full": ((n, m, d, d), (n, m)), "tied": ((n, d, d), (n,)), "diag": ((n, m, d), (n, m, d)),
                  "spherical": ((n, m), (n, m))}[t]
        return (np.broadcast_to(self.weights_prior, (n, m)).astype(float), np.broadcast_to(self.means_prior, (n, m, d)).astype(float),
                np.broadcast_to(self.means_weight, (n, m)).astype(float), np.broadcast_to(covars_prior, shapes[0]).astype(float),
                np.broadcast_to(covars_weight, shapes[1]).astype(float))

    def _validate_covars(self, c):
        n, m, d, t = self.n_components, self.n_mix, self._dim(), self.covariance_type
        if t not in COVARIANCE_TYPES:
            raise ValueError(f"covariance_type must be one of {sorted(COVARIANCE_TYPES)}, got {t!r}")
        shape = {"spherical": (n, m), "tied": (n, d, d), "diag": (n, m, d), "full": (n, m, d, d)}[t]
        if c.shape != shape:
            raise ValueError(f"{t!r} mixture covars must have shape {shape}, actual shape: {c.shape}")
        if t in ("spherical", "diag"):
            if np.any(c <= 0):
                raise ValueError(f"{t!r} mixture covars must be positive")
        else:
            for i, cv in enumerate(c.reshape(-1, d, d)):
                if not np.allclose(cv, cv.T) or np.any(np.linalg.eigvalsh(cv) <= 0):
                    raise ValueError(f"covariance {i} is not symmetric positive definite")

    def _engine_covars(self):
        c, n, m, d = self._covars_, self.n_components, self.n_mix, self._dim()
        if self.covariance_type == "full":
            return "full", c
        if self.covariance_type == "tied":
            return "full", np.broadcast_to(c[:, None], (n, m, d, d))
        if self.covariance_type == "diag":
            return "diag", c
        return "diag", np.repeat(c[:, :, None], d, axis=2)

    def _model_args(self):
        kind, covars = self._engine_covars()
        return dict(startprob=self.startprob_, transmat=self.transmat_, weights=self.weights_, means=self.means_, covars=covars,
                    covariance=kind)

    def _get_n_fit_scalars_per_param(self):
        n, m, d = self.n_components, self.n_mix, self._dim()
        return {
            "s": n - 1,
            "t": n * (n - 1),
            "m": n * m * d,
            "c": {"spherical": n * m, "diag": n * m * d, "full": n * m * d * (d + 1) // 2, "tied": n * d * (d + 1) // 2}[self.covariance_type],
            "w": n * (m - 1),
        }

    def _check(self):
        self._check_chain()
        n, m = self.n_components, self.n_mix
        self.means_ = np.asarray(self.means_, dtype=np.float64)
        if self.means_.ndim != 3 or self.means_.shape[:2] != (n, m):
            raise ValueError(f"means_ must have shape (n_components, n_mix, n_features), actual shape: {self.means_.shape}")
        self.n_features = self.means_.shape[2]
        self.weights_ = np.asarray(self.weights_, dtype=np.float64)
        if self.weights_.shape != (n, m):
            raise ValueError(f"weights_ must have shape (n_components, n_mix), actual shape: {self.weights_.shape}")
        if not np.allclose(self.weights_.sum(axis=1), 1.0):
            raise ValueError(f"rows of weights_ must sum to 1.0 (got {self.weights_.sum(axis=1)})")
        if not hasattr(self, "_covars_"):
            raise ValueError("covars_ must be set (or 'c' in init_params)")
        self._validate_covars(self._covars_)

    def _init(self, X):
        n, m = self.n_components, self.n_mix
        self._init_chain(X)
        d = self.n_features
        if self._needs_init("w", "weights_"):
            self.weights_ = np.full((n, m), 1.0 / m)
        cv = np.atleast_2d(np.cov(X.T)) + self.min_covar * np.eye(d)
        if self._needs_init("m", "means_"):
            # As hmmlearn: k-means over the states, then k-means within each state's cluster.
            rng = _check_random_state(self.random_state)
            if len(X) < n:
                raise ValueError(f"n_components={n} states need at least {n} samples, got {len(X)}")
            centres = _kmeans(X, n, rng)
            labels = ((X[:, None, :] - centres[None]) ** 2).sum(2).argmin(1)
            means = []
            for j in range(n):
                members = X[labels == j]
                means.append(_kmeans(members, m, rng) if len(members) >= m else
                             rng.multivariate_normal(centres.mean(0), cv, size=m))
            self.means_ = np.stack(means)
        if self._needs_init("c", "covars_"):
            self._covars_ = {
                "spherical": lambda: np.full((n, m), cv.mean()),
                "diag": lambda: np.tile(np.diag(cv), (n, m, 1)),
                "full": lambda: np.tile(cv, (n, m, 1, 1)),
                "tied": lambda: np.tile(cv, (n, 1, 1)),
            }[self.covariance_type]()

    def _do_estep(self, X, lengths):
        logprobs, start, trans, post, mean, second = self._trainer.e_step(**self._model_args())
        return {"nobs": len(lengths), "start": start, "trans": trans, "post_mix_sum": post, "post_sum": post.sum(1),
                "mean": mean, "centred": second}, float(np.sum(logprobs))

    def _do_mstep(self, stats):
        # hmmlearn's GMMHMM._do_mstep, with the covariance statistics about the updated means.
        self._do_mstep_chain(stats)
        d = self.n_features
        weights_prior, means_prior, means_weight, covars_prior, covars_weight = self._priors()
        n_k = stats["post_mix_sum"]
        if "w" in self.params:
            alphas_minus_one = weights_prior - 1
            self.weights_ = (n_k + alphas_minus_one) / (stats["post_sum"] + alphas_minus_one.sum(axis=1))[:, None]
        if "m" in self.params:
            m_n = means_weight[:, :, None] * means_prior + n_k[:, :, None] * stats["mean"]
            m_d = n_k + means_weight
            m_d[(self.weights_ == 0) & (m_n == 0).all(axis=-1)] = 1
            self.means_ = m_n / m_d[:, :, None]
        if "c" in self.params:
            # Σ_t γ (x − μ)(x − μ)ᵀ about the updated μ = n S + n (x̄ − μ)(x̄ − μ)ᵀ.
            shift = stats["mean"] - self.means_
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
            if self.variance_floor > 0:
                self._floor_variances()

    def _component_covariance(self, state, mix):
        c, t, d = self._covars_, self.covariance_type, self.n_features
        if t == "full":
            return c[state, mix]
        if t == "tied":
            return c[state]
        if t == "diag":
            return np.diag(c[state, mix])
        return c[state, mix] * np.eye(d)

    def _sampler(self, rng):
        def draw(state):
            mix = rng.choice(self.n_mix, p=self.weights_[state])
            return rng.multivariate_normal(self.means_[state, mix], self._component_covariance(state, mix))
        return draw


def load(path, **kwargs):
    """The model of an avmap model file: a GaussianHMM (one mixture per state) or a GMMHMM.

    ``kwargs`` go to the constructor; the model continues from the file's
    parameters (``init_params=""``).
    """
    startprob, transmat, weights, means, covars, kind = _avmap.load_model(str(path))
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
