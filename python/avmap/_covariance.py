"""Covariance forms of avmap.hmm's models: hmmlearn's four covariance types
(spherical, diag, full, tied) checked, expanded to one matrix or diagonal per
state, and made factorable for the engine."""

import numpy as np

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
