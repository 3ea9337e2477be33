"""Hyperparameters of the GP: the layout of ``theta`` (``[log lengthscales (d), log signal_var,
log noise_var]``), its defaults and box bounds, the checks, and the compiled quasi-Newton steps that
:meth:`GaussianProcess.fit(optimize="bfgs") <stlplan.gp.GaussianProcess.fit>` and
:func:`stlplan.gp.fit_many` share."""

from __future__ import annotations

import math

import numpy as np

from stlplan import kernels

from ..errors import ParameterError

__all__ = ["default_bounds"]

_DEFAULT_LENGTHSCALE = 0.5
_DEFAULT_SIGNAL_VAR = 1.0
_DEFAULT_NOISE_VAR = 1e-6
_DEFAULT_GRID = np.geomspace(0.05, 3.0, 10)


def default_bounds(d):
    """Default box bounds on the log-hyperparameters.

    Parameters
    ----------
    d : int
        Input dimension.

    Returns
    -------
    bounds : ndarray, shape (d + 2, 2)
        ``[low, high]`` of each entry of ``theta``: lengthscales in
        ``[1e-2, 1e2]`` (inputs normalized to roughly ``[-1, 1]``), signal
        variance in ``[1e-3, 1e3]`` and noise variance in ``[1e-9, 1]`` (both in
        standardized-output units when ``normalize_y=True``).
    """
    if not (isinstance(d, (int, np.integer)) and d >= 1):
        raise ParameterError(f"d: must be a positive integer, got {d!r}")
    b = np.empty((d + 2, 2))
    b[:d] = (math.log(1e-2), math.log(1e2))
    b[d] = (math.log(1e-3), math.log(1e3))
    b[d + 1] = (math.log(1e-9), 0.0)
    return b


def _default_theta(d):
    """The start log-hyperparameters without a kernel or warm start."""
    return np.log(np.r_[np.full(d, _DEFAULT_LENGTHSCALE), _DEFAULT_SIGNAL_VAR, _DEFAULT_NOISE_VAR])


def _check_theta(theta, d, name="theta"):
    theta = np.array(theta, dtype=float).reshape(-1) if theta is not None else None
    if theta is None or theta.shape != (d + 2,):
        got = None if theta is None else theta.shape
        raise ParameterError(
            f"{name}: must have shape ({d + 2},) = [log lengthscales ({d}), log signal_var, "
            f"log noise_var], got {got}"
        )
    if not np.isfinite(theta[: d + 1]).all():
        raise ParameterError(f"{name}: log lengthscales and log signal_var must be finite")
    if np.isnan(theta[d + 1]) or theta[d + 1] == np.inf:
        raise ParameterError(f"{name}: log noise_var must be finite or -inf (zero noise)")
    return theta


def _check_bounds(bounds, d):
    """``bounds`` (default :func:`default_bounds`) as a checked (d + 2, 2) array."""
    if bounds is None:
        return default_bounds(d)
    bounds = np.array(bounds, dtype=float)
    if bounds.shape != (d + 2, 2):
        raise ParameterError(f"bounds: must have shape ({d + 2}, 2), got {bounds.shape}")
    if np.isnan(bounds).any() or not (bounds[:, 0] <= bounds[:, 1]).all():
        raise ParameterError("bounds: must satisfy low <= high in every row")
    return bounds


def _check_max_iter(max_iter):
    if not (isinstance(max_iter, (int, np.integer)) and max_iter >= 1):
        raise ParameterError(f"max_iter: must be a positive integer, got {max_iter!r}")
    return int(max_iter)


def _bfgs_theta(X, Yn, theta0, bounds, max_iter, optimize_noise):
    """:func:`stlplan.kernels.gp.optimize_theta` on contiguous data with the optimizers' shared budget
    (``3 * max_iter + 2`` evaluations, as L-BFGS-B's ``maxfun`` here): ``(theta, evaluations, ok)``;
    ``ok`` False when the start's covariance needs jitter."""
    d = X.shape[1]
    out = np.empty(d + 2)
    evals, ok = kernels.optimize_theta(np.ascontiguousarray(X), np.ascontiguousarray(Yn), np.array(theta0, dtype=float),
                                    np.ascontiguousarray(bounds[:, 0]), np.ascontiguousarray(bounds[:, 1]),
                                    d + 2 if optimize_noise else d + 1, max_iter, 3 * max_iter + 2, out)
    return out, int(evals), ok
