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

import numpy as np

from . import _avmap
from ._covariance import _distribute_covar, _engine_full, _fill_covars, _spherical_values, _validate_covars
from ._hmm_base import (ConvergenceMonitor, NotFittedError, _as_frames, _BaseHMM, _check_random_state, _engine_emissions, _kmeans, _log,
                        _sklearn_kmeans)

__all__ = ["GaussianHMM", "GMMHMM", "ConvergenceMonitor", "NotFittedError", "load"]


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

    @_engine_emissions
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

    @_engine_emissions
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
