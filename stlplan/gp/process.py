"""Dense GP regression: :class:`GaussianProcess` (fit with optional hyperparameter search, predict,
log marginal likelihood and its gradient)."""

from __future__ import annotations

import math

import numpy as np

from ..errors import ParameterError, SolverError
from .hyperparameters import _DEFAULT_GRID, _bfgs_theta, _check_bounds, _check_max_iter, _check_theta, _default_theta
from .kernel import SEARDKernel
from .linalg import _LOG_2PI, _as_matrix, _cholesky, _normalize, _sqdist

__all__ = ["GaussianProcess"]


class GaussianProcess:
    """Dense GP regression with an :class:`SEARDKernel` and a constant mean.

    Several outputs that share the inputs and the hyperparameters (``Y`` of
    shape ``(n, q)``) are fitted with a single Cholesky factorization; their
    log marginal likelihoods are summed.  For separate hyperparameters per
    output fit one GP per output (see :func:`fit_many`).

    Parameters
    ----------
    kernel : SEARDKernel, optional
        Initial hyperparameters.  Defaults, chosen at :meth:`fit` time from the
        input dimension ``d``: lengthscales 0.5, signal_var 1.0,
        noise_var 1e-6.
    normalize_y : bool, default True
        Standardize each output column (subtract its mean, divide by its
        standard deviation; a column whose standard deviation is ~0 is only
        centred), exactly as scikit-learn's ``normalize_y=True``: the prior
        mean is the constant mean of the data and the hyperparameters are in
        standardized units.  ``False``: zero prior mean, raw units (as
        scikit-learn's ``normalize_y=False``).

    Attributes
    ----------
    kernel_ : SEARDKernel
        Hyperparameters after :meth:`fit`.
    theta_ : ndarray, shape (d + 2,)
        ``kernel_.theta``; pass it as ``warm_start`` on the next window.
    log_marginal_likelihood_value_ : float
        LML of the (normalized) training outputs at ``theta_``.
    jitter_ : float
        Diagonal jitter that had to be added to factorize the covariance
        (0.0 when none was needed).
    n_evals_ : int
        LML evaluations spent by the hyperparameter optimizer in the last fit.
    X_train_ : ndarray, shape (n, d)
    y_mean_, y_std_ : ndarray, shape (q,)
        Normalization constants (zeros and ones for ``normalize_y=False``).
    """

    def __init__(self, kernel=None, *, normalize_y=True):
        if kernel is not None and not isinstance(kernel, SEARDKernel):
            raise ParameterError(f"kernel: must be a SEARDKernel or None, got {type(kernel).__name__}")
        self.kernel = kernel
        self.normalize_y = bool(normalize_y)
        self._fitted = False

    # ---------------------------------------------------------------- data
    def _set_data(self, X, Y):
        X = _as_matrix(X, "X")
        Y = np.asarray(Y, dtype=float)
        if Y.ndim not in (1, 2):
            raise ParameterError(f"Y: must have shape (n,) or (n, q), got shape {Y.shape}")
        if Y.shape[0] != X.shape[0]:
            raise ParameterError(f"Y: must have the same number of rows as X ({X.shape[0]}), got {Y.shape[0]}")
        if Y.ndim == 2 and Y.shape[1] == 0:
            raise ParameterError("Y: must have at least one output column")
        if not np.isfinite(Y).all():
            raise ParameterError("Y: contains NaN or infinite values")
        self._y_1d = Y.ndim == 1
        Y2 = Y.reshape(Y.shape[0], -1)
        if self.normalize_y:
            mean, std, Yn = _normalize(Y2)
        else:
            mean = np.zeros(Y2.shape[1])
            std = np.ones(Y2.shape[1])
            Yn = Y2
        n, d = X.shape
        XT = np.ascontiguousarray(X.T)
        D = XT[:, :, None] - XT[:, None, :]
        D *= D
        self.X_train_ = X
        self.y_mean_ = mean
        self.y_std_ = std
        self._Yn = np.asfortranarray(Yn)
        self._D2 = D.reshape(d, n * n)  # per-dimension squared differences
        self._n, self._d = n, d

    def _core(self, theta, grad):
        """LML (and gradient) at ``theta`` on the stored data.

        Returns ``(lml, grad_or_None, L, alpha, jitter, Linv_or_None)``.
        """
        n, d = self._n, self._d
        inv_ls2 = np.exp(-2.0 * theta[:d])
        s = math.exp(theta[d])
        noise = math.exp(theta[d + 1])
        Kf = np.exp(-0.5 * (inv_ls2 @ self._D2)).reshape(n, n)
        Kf *= s
        K = Kf.copy()
        K.flat[:: n + 1] += noise
        L, jitter = _cholesky(K)
        Linv = None
        Yn = self._Yn
        from scipy.linalg import lapack

        alpha, _ = lapack.dpotrs(L, Yn, lower=1)
        q = Yn.shape[1]
        lml = (
            -0.5 * float(np.einsum("ij,ij->", Yn, alpha))
            - q * float(np.log(L.diagonal()).sum())
            - 0.5 * q * n * _LOG_2PI
        )
        g = None
        if grad:
            Linv, _ = lapack.dtrtri(L, lower=1)  # L^-1, not dpotri's K^-1: predict reuses it (see _finish)
            W = alpha @ alpha.T
            Ki = Linv.T @ Linv
            W -= q * Ki
            WK = W * Kf
            g = np.empty(d + 2)
            g[:d] = 0.5 * (self._D2 @ WK.reshape(-1)) * inv_ls2
            g[d] = 0.5 * float(WK.sum())
            g[d + 1] = 0.5 * noise * float(W.trace())
        return lml, g, L, alpha, jitter, Linv

    def _finish(self, theta, core):
        lml, _, L, alpha, jitter, Linv = core
        if Linv is None:
            from scipy.linalg import lapack

            Linv, _ = lapack.dtrtri(L, lower=1)
        d = self._d
        self.theta_ = theta
        self._kernel = None
        self._inv_ls = np.exp(-theta[:d])
        self._s = math.exp(theta[d])
        self._noise = math.exp(theta[d + 1])
        self._XlT = np.ascontiguousarray(self.X_train_.T * self._inv_ls[:, None])
        self._alpha = alpha
        self._LinvT = np.ascontiguousarray(Linv.T)
        self.jitter_ = jitter
        self.log_marginal_likelihood_value_ = lml
        self._fitted = True

    @property
    def kernel_(self):
        """SEARDKernel : Fitted hyperparameters (built on first access)."""
        self._check_fitted()
        if self._kernel is None:
            self._kernel = SEARDKernel.from_theta(self.theta_)
        return self._kernel

    # ----------------------------------------------------------------- fit
    def fit(
        self,
        X,
        Y,
        *,
        optimize=None,
        warm_start=None,
        max_iter=5,
        optimize_noise=False,
        bounds=None,
        grid=None,
    ):
        """Fit the GP, optionally choosing hyperparameters by marginal likelihood.

        Parameters
        ----------
        X : array_like, shape (n, d)
            Training inputs.
        Y : array_like, shape (n,) or (n, q)
            Training outputs; ``q`` columns share one Cholesky factorization
            and one set of hyperparameters.
        optimize : {None, "lbfgs", "bfgs", "grid"}, default None
            ``None``: use the start hyperparameters as they are.
            ``"lbfgs"``: at most ``max_iter`` L-BFGS-B iterations (scipy) on
            the negative LML with its analytic gradient, within ``bounds``.
            ``"bfgs"``: the same budget of compiled quasi-Newton iterations
            (:func:`stlplan.kernels.gp.optimize_theta`: BFGS steps projected
            onto the bounds, a backtracking and extrapolating line search),
            much cheaper on cBOT's ~10-point windows and as good there
            (docs/decisions/016-compiled-bfgs-hyperparameter-steps.md);
            L-BFGS-B, whose first step explores further, is the more robust
            choice for large or badly scaled problems.
            ``"grid"``: evaluate the LML (batched) for every lengthscale in
            ``grid`` and keep the best; signal and noise variance stay at
            their start values.  In both cases the start point is among the
            candidates, so the LML never decreases.
        warm_start : array_like, shape (d + 2,), optional
            Start log-hyperparameters (e.g. ``theta_`` of the previous
            window); overrides ``kernel``.
        max_iter : int, default 5
            L-BFGS-B iteration limit (each iteration costs ~1-2 LML
            evaluations; at most ``3 * max_iter + 2`` evaluations in all).
        optimize_noise : bool, default False
            Also optimize ``log noise_var`` (L-BFGS only); otherwise it is
            held fixed.
        bounds : array_like, shape (d + 2, 2), optional
            Box on ``theta``; default :func:`default_bounds`.  The start point
            is clipped into it when optimizing.
        grid : array_like, shape (G,) or (G, d), optional
            Candidate lengthscales for ``optimize="grid"``: isotropic values
            or full lengthscale vectors.  Default: 10 isotropic values
            ``geomspace(0.05, 3, 10)``.

        Returns
        -------
        self : GaussianProcess
            The fitted hyperparameters are ``self.theta_`` (pass back as
            ``warm_start``) and ``self.kernel_``.
        """
        if optimize not in (None, "lbfgs", "bfgs", "grid"):
            raise ParameterError(f"optimize: must be None, 'lbfgs', 'bfgs' or 'grid', got {optimize!r}")
        self._fitted = False  # a refit that fails leaves the model unfitted, not stale
        self._set_data(X, Y)
        d = self._d
        if warm_start is not None:
            theta0 = _check_theta(warm_start, d, "warm_start")
        elif self.kernel is not None:
            if self.kernel.n_dims != d:
                raise ParameterError(f"kernel: has {self.kernel.n_dims} lengthscales but X has {d} columns")
            theta0 = self.kernel.theta
        else:
            theta0 = _default_theta(d)
        self.n_evals_ = 0
        if optimize is None:
            self._finish(theta0, self._core(theta0, grad=False))
            return self
        bounds = _check_bounds(bounds, d)
        if optimize in ("lbfgs", "bfgs"):
            fit = self._fit_lbfgs if optimize == "lbfgs" else self._fit_bfgs
            fit(theta0, bounds, _check_max_iter(max_iter), bool(optimize_noise))
        else:
            self._fit_grid(theta0, bounds, grid)
        return self

    def _fit_bfgs(self, theta0, bounds, max_iter, optimize_noise):
        """Compiled quasi-Newton steps (:func:`stlplan.kernels.gp.optimize_theta`); scipy's
        L-BFGS-B (:meth:`_fit_lbfgs`) when the start's covariance needs jitter."""
        theta, evals, ok = _bfgs_theta(self.X_train_, self._Yn, theta0, bounds, max_iter, optimize_noise)
        if not ok:
            self._fit_lbfgs(theta0, bounds, max_iter, optimize_noise)
            return
        self.n_evals_ = evals
        self._finish(theta, self._core(theta, grad=False))

    def _fit_lbfgs(self, theta0, bounds, max_iter, optimize_noise):
        d = self._d
        nfree = d + 2 if optimize_noise else d + 1
        theta = np.clip(theta0, bounds[:, 0], bounds[:, 1])
        if not optimize_noise:
            theta[d + 1] = theta0[d + 1]  # held fixed, may be -inf (no noise)
        best = [math.inf, None, None]

        def fun(x):
            th = theta.copy()
            th[:nfree] = x
            core = self._core(th, grad=True)
            self.n_evals_ += 1
            f = -core[0]
            if f < best[0]:
                best[0], best[1], best[2] = f, th, core
            return f, -core[1][:nfree]

        from scipy.optimize import minimize  # (imported on first use: most plans never need it)

        minimize(
            fun,
            theta[:nfree],
            jac=True,
            method="L-BFGS-B",
            bounds=bounds[:nfree],
            options={"maxiter": max_iter, "maxfun": 3 * max_iter + 2},
        )
        if best[1] is None:  # pragma: no cover - minimize always evaluates x0
            best[1] = theta
            best[2] = self._core(theta, grad=False)
        self._finish(best[1], best[2])

    def _fit_grid(self, theta0, bounds, grid):
        n, d = self._n, self._d
        if grid is None:
            grid = _DEFAULT_GRID
        grid = np.asarray(grid, dtype=float)
        if grid.ndim == 1:
            grid = np.repeat(grid[:, None], d, axis=1)
        if grid.ndim != 2 or grid.shape[1] != d or grid.shape[0] == 0:
            raise ParameterError(f"grid: must have shape (G,) or (G, {d}), got {np.shape(grid)}")
        if not (np.isfinite(grid).all() and (grid > 0).all()):
            raise ParameterError("grid: lengthscales must be finite and > 0")
        start = np.clip(theta0, bounds[:, 0], bounds[:, 1])
        start[d + 1] = theta0[d + 1]
        log_ls = np.vstack([start[:d], np.log(grid)])
        s = math.exp(start[d])
        noise = math.exp(start[d + 1])
        Yn = self._Yn
        q = Yn.shape[1]
        K = np.exp(-0.5 * (np.exp(-2.0 * log_ls) @ self._D2)).reshape(-1, n, n)
        K *= s
        K[:, np.arange(n), np.arange(n)] += noise
        try:
            L = np.linalg.cholesky(K)
        except np.linalg.LinAlgError:
            lml = np.empty(len(log_ls))
            for i, row in enumerate(log_ls):
                lml[i] = self._core(np.r_[row, start[d:]], grad=False)[0]
        else:
            z = np.linalg.solve(L, np.broadcast_to(Yn, (len(log_ls), n, q)))
            logdet = np.log(np.diagonal(L, axis1=1, axis2=2)).sum(axis=1)
            lml = -0.5 * (z * z).sum(axis=(1, 2)) - q * logdet - 0.5 * q * n * _LOG_2PI
        self.n_evals_ = len(log_ls)
        i = int(np.nanargmax(lml)) if np.isfinite(lml).any() else 0
        theta = np.r_[log_ls[i], start[d:]]
        self._finish(theta, self._core(theta, grad=False))

    # ------------------------------------------------------------- predict
    def _check_fitted(self):
        if not self._fitted:
            raise SolverError("GaussianProcess: not fitted; call fit(X, Y) first")

    def predict(self, Xs, return_std=True, include_noise=False):
        """Posterior mean and (marginal) standard deviation.

        Parameters
        ----------
        Xs : array_like, shape (m, d)
            Query points.
        return_std : bool, default True
            Also return the standard deviation (diagonal of the posterior
            covariance only; the full covariance is never formed).
        include_noise : bool, default False
            ``False``: std of the latent function ``f`` (what acquisition
            functions want).  ``True``: std of a new noisy observation
            ``y = f + eps``, i.e. ``noise_var`` added to the variance -- this
            is what scikit-learn's ``predict(return_std=True)`` returns when
            the noise is a ``WhiteKernel``.

        Returns
        -------
        mean : ndarray, shape (m,) or (m, q)
            Shape follows ``Y`` given to :meth:`fit`.
        std : ndarray, shape (m,) or (m, q)
            Only when ``return_std``; the variance is clipped at 0.
        """
        self._check_fitted()
        Xs = _as_matrix(Xs, "Xs", self._d)
        XsT = np.ascontiguousarray(Xs.T * self._inv_ls[:, None])
        Ks = np.exp(-0.5 * _sqdist(XsT, self._XlT))  # (m, n)
        Ks *= self._s
        mean = Ks @ self._alpha
        mean *= self.y_std_
        mean += self.y_mean_
        if self._y_1d:
            mean = mean[:, 0]
        if not return_std:
            return mean
        v = Ks @ self._LinvT
        var = self._s - np.einsum("ij,ij->i", v, v)
        if include_noise:
            var += self._noise
        np.maximum(var, 0.0, out=var)
        sd = np.sqrt(var)
        if self._y_1d:
            sd *= self.y_std_[0]
        else:
            sd = np.multiply.outer(sd, self.y_std_)
        return mean, sd

    def log_marginal_likelihood(self, theta=None, eval_gradient=False):
        """Log marginal likelihood of the (normalized) training outputs.

        ``log p(Y | X, theta) = sum_over_outputs [-0.5 y^T K^{-1} y
        - 0.5 log|K| - 0.5 n log(2 pi)]`` with ``K = k(X, X) + noise_var I``
        (plus ``jitter_`` if factorization needed it).  Same value and
        convention as scikit-learn's ``log_marginal_likelihood`` (no Jacobian
        of the output normalization).

        Parameters
        ----------
        theta : array_like, shape (d + 2,), optional
            ``[log lengthscales, log signal_var, log noise_var]``; default the
            fitted ``theta_``.
        eval_gradient : bool, default False
            Also return the analytic gradient.

        Returns
        -------
        lml : float
        grad : ndarray, shape (d + 2,)
            ``d lml / d theta`` (only when ``eval_gradient``); the noise entry
            is 0 when ``noise_var = 0``.
        """
        self._check_fitted()
        theta = self.theta_ if theta is None else _check_theta(theta, self._d)
        lml, g, *_ = self._core(theta, grad=eval_gradient)
        return (lml, g) if eval_gradient else lml
