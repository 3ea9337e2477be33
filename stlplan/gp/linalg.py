"""Dense linear algebra on the GP's tiny matrices: checked input arrays, squared distances, output
normalization, and the Cholesky factorization with jitter escalation."""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError, SolverError

_LOG_2PI = math.log(2.0 * math.pi)
# Jitter added to the diagonal when a Cholesky factorization fails, relative
# to the mean of the diagonal; tried in this order.
_REL_JITTERS = (1e-10, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4)
# Standard deviations of an output column below this (relative to
# max(1, |mean|)) are treated as zero: the column is only centred.
_CONSTANT_STD = 1e-12


def _as_matrix(A, name, d=None):
    """``A`` as a finite float64 array of shape (n, d)."""
    A = np.asarray(A, dtype=float)
    if A.ndim != 2:
        raise ParameterError(f"{name}: must be a 2-D array of shape (n, d), got shape {A.shape}")
    if A.shape[0] == 0 or A.shape[1] == 0:
        raise ParameterError(f"{name}: must have at least one row and one column, got shape {A.shape}")
    if d is not None and A.shape[1] != d:
        raise ParameterError(f"{name}: must have {d} columns (input dimension), got {A.shape[1]}")
    if not np.isfinite(A).all():
        raise ParameterError(f"{name}: contains NaN or infinite values")
    return A


def _sqdist(AT, BT):
    """Squared Euclidean distances between columns of AT (d, n) and BT (d, m) -> (n, m)."""
    r = np.subtract.outer(AT[0], BT[0])
    r *= r
    for j in range(1, AT.shape[0]):
        t = np.subtract.outer(AT[j], BT[j])
        t *= t
        r += t
    return r


def _normalize(Y2):
    """Column means, standard deviations (1 where a column is constant) and the normalized
    outputs of Y2 (n, q)."""
    mean = Y2.mean(axis=0)
    Yn = Y2 - mean
    std = np.sqrt(np.einsum("ij,ij->j", Yn, Yn) / Yn.shape[0])
    std[std <= _CONSTANT_STD * np.maximum(1.0, np.abs(mean))] = 1.0
    Yn /= std
    return mean, std, Yn


def _cholesky(K):
    """Lower Cholesky factor of ``K`` with jitter escalation.

    Returns ``(L, jitter)``; ``K`` is not modified.  Raises SolverError when
    even the largest jitter fails.
    """
    from scipy.linalg import lapack  # (imported on first use; its cost: docs/decisions/020-kernels-ahead-of-time.md)

    L, info = lapack.dpotrf(K, lower=1, clean=1)
    if info == 0:
        return L, 0.0
    n = K.shape[0]
    scale = float(K.diagonal().mean())
    if not (scale > 0.0 and math.isfinite(scale)):
        scale = 1.0
    for rel in _REL_JITTERS:
        jitter = rel * scale
        Kj = K.copy()
        Kj.flat[:: n + 1] += jitter
        L, info = lapack.dpotrf(Kj, lower=1, clean=1)
        if info == 0:
            return L, jitter
    raise SolverError(
        f"Cholesky factorization of the {n}x{n} GP covariance failed even with "
        f"jitter {_REL_JITTERS[-1]:g} x mean(diag); the covariance is not positive "
        "definite (check the inputs and hyperparameters)"
    )
