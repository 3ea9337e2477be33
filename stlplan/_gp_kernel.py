"""Compiled GP fit-and-predict at fixed hyperparameters (numba), for :func:`stlplan.gp.fit_many`.

cBOT fits one GP per model (objective and each constraint) on ~10 points
and predicts them on ~130 candidates, thousands of times per plan; nine in
ten of those fits keep the previous window's hyperparameters. At these
sizes the numpy/LAPACK version (:class:`stlplan.gp.GaussianProcess`, which
stays the reference and is checked against scikit-learn) spends most of
its time in call overhead; here a fit and its predictions are one loop:
output normalization, squared-exponential ARD covariance, Cholesky,
posterior mean and latent standard deviation, the same formulas.

A module of its own, like :mod:`stlplan._lead_kernel`: numba caches
compiled functions only when they and what they call are module-level.
"""

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def fit_predict(X, Y, Xs, thetas, const_std, mean, std):  # pragma: no cover - compiled
    """Fit one GP per column of Y (n, q) on X (n, d) at log-hyperparameters ``thetas`` (q, d + 2)
    (``[log lengthscales, log signal_var, log noise_var]``) and write its posterior mean and latent
    standard deviation at Xs (m, d) into ``mean`` and ``std`` (m, q).

    Outputs are normalized as ``GaussianProcess(normalize_y=True)`` does (a column whose standard
    deviation is below ``const_std * max(1, |mean|)`` is only centred). Returns False, leaving the
    rest unwritten, when a covariance is not positive definite without jitter (the caller then
    takes the reference path, which adds jitter)."""
    n, d = X.shape
    m = Xs.shape[0]
    q = Y.shape[1]
    K = np.empty((n, n))
    a = np.empty(n)
    ks = np.empty(n)
    inv = np.empty(d)
    for j in range(q):
        mu = 0.0
        for i in range(n):
            mu += Y[i, j]
        mu /= n
        ss = 0.0
        for i in range(n):
            a[i] = Y[i, j] - mu
            ss += a[i] * a[i]
        sd = math.sqrt(ss / n)
        if sd <= const_std * max(1.0, abs(mu)):
            sd = 1.0
        for i in range(n):
            a[i] /= sd
        for k in range(d):
            inv[k] = math.exp(-2.0 * thetas[j, k])
        s = math.exp(thetas[j, d])
        noise = math.exp(thetas[j, d + 1])
        # covariance, then its lower Cholesky factor in place
        for i in range(n):
            for l_ in range(i + 1):
                r = 0.0
                for k in range(d):
                    t = X[i, k] - X[l_, k]
                    r += inv[k] * t * t
                K[i, l_] = s * math.exp(-0.5 * r)
            K[i, i] += noise
        for c in range(n):
            v = K[c, c]
            for k in range(c):
                v -= K[c, k] * K[c, k]
            if not v > 0.0:
                return False
            v = math.sqrt(v)
            K[c, c] = v
            for i in range(c + 1, n):
                w = K[i, c]
                for k in range(c):
                    w -= K[i, k] * K[c, k]
                K[i, c] = w / v
        # alpha = K^-1 y: forward then backward substitution
        for i in range(n):
            w = a[i]
            for k in range(i):
                w -= K[i, k] * a[k]
            a[i] = w / K[i, i]
        for i in range(n - 1, -1, -1):
            w = a[i]
            for k in range(i + 1, n):
                w -= K[k, i] * a[k]
            a[i] = w / K[i, i]
        for p in range(m):
            f = 0.0
            for i in range(n):
                r = 0.0
                for k in range(d):
                    t = Xs[p, k] - X[i, k]
                    r += inv[k] * t * t
                ks[i] = s * math.exp(-0.5 * r)
                f += ks[i] * a[i]
            mean[p, j] = f * sd + mu
            # latent variance s - |L^-1 k|^2
            vv = 0.0
            for i in range(n):
                w = ks[i]
                for k in range(i):
                    w -= K[i, k] * ks[k]
                w /= K[i, i]
                ks[i] = w
                vv += w * w
            var = s - vv
            std[p, j] = math.sqrt(var) * sd if var > 0.0 else 0.0
    return True
