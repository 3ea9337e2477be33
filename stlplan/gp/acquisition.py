"""Acquisition functions of constrained Bayesian optimization: expected improvement, probability of
feasibility, constrained EI and its incumbent, the standard normal density.

cBOT computes CEI with the compiled kernel :func:`stlplan.kernels.acquisition.constrained_ei` (the
same formulas, one loop, no scipy import); these numpy forms are its reference."""


from __future__ import annotations

import math

import numpy as np

from .. import kernels
from ..errors import ParameterError

__all__ = ["normal_pdf", "expected_improvement", "probability_of_feasibility", "best_feasible", "constrained_ei",
           "models_cei", "models_pof"]

_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)


def ndtr(x):
    """The standard normal distribution function (``scipy.special.ndtr``, imported on first use)."""
    from scipy.special import ndtr as _ndtr

    return _ndtr(x)


def normal_pdf(z):
    """Standard normal density ``exp(-z**2 / 2) / sqrt(2 pi)`` (numpy, no scipy.stats).

    Parameters
    ----------
    z : array_like, any shape

    Returns
    -------
    ndarray, same shape as ``z``
    """
    z = np.asarray(z, dtype=float)
    return np.exp(-0.5 * z * z) * _INV_SQRT_2PI


def expected_improvement(mu, sigma, best, *, tiny=1e-12):
    """Expected improvement for *minimization*.

    ``EI(x) = E[max(best - f(x), 0)]`` for ``f(x) ~ N(mu, sigma**2)``:
    ``EI = (best - mu) * Phi(z) + sigma * phi(z)`` with
    ``z = (best - mu) / sigma``.  This is the standard, correct closed form
    (Jones et al., 1998).  Note the cBOT paper writes
    ``z * Phi(z) + sigma * phi(z)``, which mixes a standardized first term
    with an unstandardized second one; the correct expression is
    ``sigma * (z * Phi(z) + phi(z))``, i.e. the one used here.

    Where ``sigma <= tiny`` the value is the ``sigma -> 0`` limit
    ``max(best - mu, 0)``, which is 0 at sampled points (where
    ``mu >= best``), so EI is continuous in ``sigma``.  Results are clipped at
    0 against round-off.

    Parameters
    ----------
    mu : array_like, shape (m,)
        Posterior mean of the objective (any shape broadcasting with sigma).
    sigma : array_like, shape (m,)
        Posterior standard deviation of the latent objective (>= 0).
    best : float
        Incumbent: the best (smallest) feasible observed objective.
    tiny : float, default 1e-12
        Threshold below which ``sigma`` is treated as zero.

    Returns
    -------
    ei : ndarray, shape (m,)
        Non-negative expected improvement.
    """
    mu = np.asarray(mu, dtype=float)
    sigma = np.asarray(sigma, dtype=float)
    best = float(best)
    if not math.isfinite(best):
        raise ParameterError(f"best: must be a finite number, got {best!r}")
    imp = best - mu
    ok = sigma > tiny
    if ok.all():
        z = imp / sigma
        ei = imp * ndtr(z) + sigma * normal_pdf(z)
    else:
        s = np.where(ok, sigma, 1.0)
        z = imp / s
        ei = np.where(ok, imp * ndtr(z) + s * normal_pdf(z), imp)
    return np.maximum(ei, 0.0)


def probability_of_feasibility(mu_c, sigma_c, *, tiny=1e-12):
    """Probability that every constraint ``c_k(x) <= 0`` holds.

    ``PoF(x) = prod_k Phi(-mu_k / sigma_k)`` (independent GPs per
    constraint).  Where ``sigma_k <= tiny`` the factor is the indicator
    ``mu_k <= 0``.

    Parameters
    ----------
    mu_c : array_like, shape (m, K) or (m,)
        Posterior means of the constraints (1-D: a single constraint).
    sigma_c : array_like, same shape as ``mu_c``
        Posterior standard deviations (>= 0).
    tiny : float, default 1e-12

    Returns
    -------
    pof : ndarray, shape (m,)
        Values in ``[0, 1]``.
    """
    mu_c = np.asarray(mu_c, dtype=float)
    sigma_c = np.asarray(sigma_c, dtype=float)
    if mu_c.shape != sigma_c.shape:
        raise ParameterError(f"sigma_c: must have the same shape as mu_c {mu_c.shape}, got {sigma_c.shape}")
    if mu_c.ndim not in (1, 2):
        raise ParameterError(f"mu_c: must have shape (m, K) or (m,), got {mu_c.shape}")
    ok = sigma_c > tiny
    if ok.all():
        p = ndtr(-mu_c / sigma_c)
    else:
        p = np.where(ok, ndtr(-mu_c / np.where(ok, sigma_c, 1.0)), (mu_c <= 0.0).astype(float))
    return p if p.ndim == 1 else p.prod(axis=1)


def best_feasible(y, c):
    """Best (smallest) objective among feasible samples.

    Parameters
    ----------
    y : array_like, shape (n,)
        Observed objectives.
    c : array_like, shape (n, K) or (n,)
        Observed constraint values; a sample is feasible when all are <= 0.

    Returns
    -------
    best : float or None
        ``None`` when no sample is feasible (use the PoF fallback of
        :func:`constrained_ei`).
    """
    y = np.asarray(y, dtype=float).reshape(-1)
    c = np.asarray(c, dtype=float)
    c = c.reshape(c.shape[0], -1) if c.ndim else c.reshape(1, 1)
    if c.shape[0] != y.shape[0]:
        raise ParameterError(f"c: must have as many rows as y ({y.shape[0]}), got {c.shape[0]}")
    feas = (c <= 0.0).all(axis=1)
    return float(y[feas].min()) if feas.any() else None


def constrained_ei(mu, sigma, mu_c, sigma_c, best, *, tiny=1e-12):
    """Constrained expected improvement ``EI(x) * PoF(x)`` (Gardner et al., 2014).

    When no sampled point is feasible there is no incumbent (``best is
    None``); the standard fallback (Gelbart et al., 2014) is then to maximize
    the probability of feasibility alone, so this returns ``PoF(x)``.

    Parameters
    ----------
    mu, sigma : array_like, shape (m,)
        Objective posterior mean and latent standard deviation.
    mu_c, sigma_c : array_like, shape (m, K) or (m,)
        Constraint posterior means and standard deviations
        (constraints are ``c_k(x) <= 0``).
    best : float or None
        Best feasible observed objective (see :func:`best_feasible`), or
        ``None`` when no sample is feasible.
    tiny : float, default 1e-12

    Returns
    -------
    acq : ndarray, shape (m,)
        To be maximized over the candidates.
    """
    pof = probability_of_feasibility(mu_c, sigma_c, tiny=tiny)
    if best is None:
        return pof
    ei = expected_improvement(mu, sigma, best, tiny=tiny)
    if ei.shape != pof.shape:
        raise ParameterError(f"mu, sigma: the objective has shape {ei.shape} but mu_c, sigma_c give {pof.shape}")
    return ei * pof


def models_cei(mu, sd, best, *, tiny=1e-12) -> np.ndarray:
    """:func:`constrained_ei` of candidates whose models are columns: ``mu``, ``sd`` (m, 1 + K), column 0 the
    objective, the others the constraints; compiled (:func:`stlplan.kernels.acquisition.constrained_ei`)."""
    return kernels.constrained_ei(np.ascontiguousarray(mu, dtype=float), np.ascontiguousarray(sd, dtype=float),
                                  best is not None, 0.0 if best is None else float(best), float(tiny))


def models_pof(mu, sd, *, tiny=1e-12) -> np.ndarray:
    """:func:`probability_of_feasibility` of the constraint columns 1.. of ``mu``, ``sd`` (m, 1 + K); compiled."""
    return kernels.feasibility(np.ascontiguousarray(mu, dtype=float), np.ascontiguousarray(sd, dtype=float), 1,
                               float(tiny))
