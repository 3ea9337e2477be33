"""The objective and constraint GPs of one cBOT window, fitted and predicted together
(:func:`fit_many`; compiled when it can be, :class:`~stlplan.gp.GaussianProcess` otherwise)."""

from __future__ import annotations

import numpy as np

from stlplan import kernels

from ..errors import ParameterError
from .hyperparameters import _bfgs_theta, _check_bounds, _check_max_iter, _check_theta, _default_theta
from .linalg import _as_matrix, _normalize
from .process import GaussianProcess

__all__ = ["fit_many"]


def fit_many(
    X,
    Y,
    Xs,
    thetas=None,
    *,
    optimize="lbfgs",
    max_iter=5,
    optimize_noise=False,
    bounds=None,
    grid=None,
    normalize_y=True,
    share_hyperparameters=False,
    include_noise=False,
):
    """Fit the objective and constraint GPs and predict them all on ``Xs``.

    Parameters
    ----------
    X : array_like, shape (n, d)
        Sampled inputs.
    Y : array_like, shape (n, q)
        Outputs, e.g. ``[J, c_1, ..., c_K]`` (``q = 1 + K``).
    Xs : array_like, shape (m, d)
        Candidate points.
    thetas : array_like, shape (q, d + 2) or (d + 2,), optional
        Warm-start log-hyperparameters per output (e.g. the ``thetas`` this
        function returned on the previous window); a single row is used for
        every output.  Default: the :class:`GaussianProcess` defaults.
    optimize, max_iter, optimize_noise, bounds, grid
        As in :meth:`GaussianProcess.fit`.
    normalize_y : bool, default True
    share_hyperparameters : bool, default False
        ``False``: one GP per output, each with its own hyperparameters.
        ``True``: one GP on all columns (one Cholesky, one ``theta``
        maximizing the summed LML; warm-started from ``thetas[0]``).
    include_noise : bool, default False
        As in :meth:`GaussianProcess.predict`.

    Returns
    -------
    mean : ndarray, shape (m, q)
    std : ndarray, shape (m, q)
    thetas : ndarray, shape (q, d + 2)
        Fitted log-hyperparameters (identical rows when shared).
    """
    X = _as_matrix(X, "X")
    Y = np.asarray(Y, dtype=float)
    if Y.ndim != 2:
        raise ParameterError(f"Y: must have shape (n, q), got shape {Y.shape}")
    n, d = X.shape
    q = Y.shape[1]
    Xs = _as_matrix(Xs, "Xs", d)
    if thetas is not None:
        thetas = np.asarray(thetas, dtype=float)
        if thetas.ndim == 1:
            thetas = np.broadcast_to(thetas, (q, thetas.size))
        if thetas.shape != (q, d + 2):
            raise ParameterError(f"thetas: must have shape ({q}, {d + 2}) or ({d + 2},), got {thetas.shape}")
    if optimize in (None, "bfgs") and normalize_y and not share_hyperparameters and not include_noise:
        # one GP per output, compiled (stlplan.kernels.gp): the hyperparameter steps of
        # GaussianProcess.fit(optimize="bfgs"), then the fit-and-predict at the hyperparameters, the
        # same formulas as GaussianProcess.fit/predict (tests compare them); the reference path below
        # when a covariance needs jitter
        if not np.isfinite(Y).all():
            raise ParameterError("Y: contains NaN or infinite values")
        if thetas is None:
            th = np.tile(_default_theta(d), (q, 1))
        else:
            for row in thetas:
                _check_theta(row, d, "thetas")
            th = np.array(thetas, dtype=float)
        y_mean, y_std, Yn = _normalize(Y)
        Xc, Yn = np.ascontiguousarray(X), np.ascontiguousarray(Yn)
        ok = True
        if optimize == "bfgs":
            b = _check_bounds(bounds, d)
            it = _check_max_iter(max_iter)
            for j in range(q):
                theta, _, ok = _bfgs_theta(Xc, Yn[:, j:j + 1], th[j], b, it, optimize_noise)
                if not ok:
                    break
                th[j] = theta
        if ok:
            mean = np.empty((Xs.shape[0], q))
            std = np.empty((Xs.shape[0], q))
            if kernels.fit_predict(Xc, Yn, y_mean, y_std, np.ascontiguousarray(Xs), th, mean, std):
                return mean, std, th
    kw = dict(optimize=optimize, max_iter=max_iter, optimize_noise=optimize_noise, bounds=bounds, grid=grid)
    if share_hyperparameters:
        gp = GaussianProcess(normalize_y=normalize_y)
        gp.fit(X, Y, warm_start=None if thetas is None else thetas[0], **kw)
        mean, std = gp.predict(Xs, include_noise=include_noise)
        return mean, std, np.tile(gp.theta_, (q, 1))
    m = Xs.shape[0]
    mean = np.empty((m, q))
    std = np.empty((m, q))
    out = np.empty((q, d + 2))
    for j in range(q):
        gp = GaussianProcess(normalize_y=normalize_y)
        gp.fit(X, Y[:, j], warm_start=None if thetas is None else thetas[j], **kw)
        mean[:, j], std[:, j] = gp.predict(Xs, include_noise=include_noise)
        out[j] = gp.theta_
    return mean, std, out
