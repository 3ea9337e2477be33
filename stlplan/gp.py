"""Small, fast, dense Gaussian-process regression and acquisition functions.

This module serves the single-robot planner (cBOT), which runs constrained
Bayesian optimization over a short window of 2-D controls.  Every planner
iteration fits a GP on ``p ~ 10-40`` samples (one objective and ``K ~ 1-4``
constraint values) and predicts on ``~200-600`` candidates; that happens
thousands of times per plan, so the code below is written for low per-call
overhead on tiny matrices rather than for asymptotics:

* LAPACK is called through :mod:`scipy.linalg.lapack` (``dpotrf``, ``dpotrs``,
  ``dtrtri``), which is the routine :func:`scipy.linalg.cholesky` and
  :func:`scipy.linalg.cho_solve` end up in, minus ~5 us of wrapper overhead
  per call.
* ``L^{-1}`` is formed once per fit (an ``n x n`` triangular inverse), so a
  prediction's ``v = L^{-1} k(X, x*)`` is a matrix product instead of a
  triangular solve with ``m`` right-hand sides (about 3x faster for
  ``n=20, m=200``).  Only the predictive variance's diagonal is ever formed.
* Squared distances are built one input dimension at a time from scaled,
  contiguous coordinates (fastest layout for ``d = 2``).
* Tiny matrices are much slower with several BLAS threads: wrap the whole
  plan in :func:`single_threaded_blas`.

Model
-----
The prior is ``f ~ GP(m, k)`` with the squared-exponential ARD kernel
``k(a, b) = signal_var * exp(-0.5 * sum_j ((a_j - b_j) / lengthscales_j)**2)``
and i.i.d. Gaussian observation noise of variance ``noise_var``.  With
``normalize_y=True`` (default, as scikit-learn's ``normalize_y``) each output
column is standardized -- its sample mean is subtracted (a constant prior mean
equal to the mean of the data) and it is divided by its sample standard
deviation -- before fitting, and predictions are mapped back; ``signal_var``
and ``noise_var`` are then in units of the standardized outputs.  With
``normalize_y=False`` the prior mean is zero and nothing is rescaled.

Hyperparameter vectors ``theta`` are always laid out as
``[log lengthscales (d), log signal_var, log noise_var]`` (length ``d + 2``).
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr

from stlplan import kernels
from stlplan.errors import SolverError

__all__ = [
    "SEARDKernel",
    "GaussianProcess",
    "default_bounds",
    "fit_many",
    "expected_improvement",
    "probability_of_feasibility",
    "constrained_ei",
    "best_feasible",
    "normal_pdf",
    "single_threaded_blas",
]

_LOG_2PI = math.log(2.0 * math.pi)
_INV_SQRT_2PI = 1.0 / math.sqrt(2.0 * math.pi)
# Jitter added to the diagonal when a Cholesky factorization fails, relative
# to the mean of the diagonal; tried in this order.
_REL_JITTERS = (1e-10, 1e-9, 1e-8, 1e-7, 1e-6, 1e-5, 1e-4)
# Standard deviations of an output column below this (relative to
# max(1, |mean|)) are treated as zero: the column is only centred.
_CONSTANT_STD = 1e-12

_DEFAULT_LENGTHSCALE = 0.5
_DEFAULT_SIGNAL_VAR = 1.0
_DEFAULT_NOISE_VAR = 1e-6
_DEFAULT_GRID = np.geomspace(0.05, 3.0, 10)


# --------------------------------------------------------------------------
# small helpers
# --------------------------------------------------------------------------
def _as_matrix(A, name, d=None):
    """``A`` as a finite float64 array of shape (n, d)."""
    A = np.asarray(A, dtype=float)
    if A.ndim != 2:
        raise ValueError(f"{name} must be a 2-D array of shape (n, d), got shape {A.shape}")
    if A.shape[0] == 0 or A.shape[1] == 0:
        raise ValueError(f"{name} must have at least one row and one column, got shape {A.shape}")
    if d is not None and A.shape[1] != d:
        raise ValueError(f"{name} must have {d} columns (input dimension), got {A.shape[1]}")
    if not np.isfinite(A).all():
        raise ValueError(f"{name} contains NaN or infinite values")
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


def _check_bounds(bounds, d):
    """``bounds`` (default :func:`default_bounds`) as a checked (d + 2, 2) array."""
    if bounds is None:
        return default_bounds(d)
    bounds = np.array(bounds, dtype=float)
    if bounds.shape != (d + 2, 2):
        raise ValueError(f"bounds must have shape ({d + 2}, 2), got {bounds.shape}")
    if np.isnan(bounds).any() or not (bounds[:, 0] <= bounds[:, 1]).all():
        raise ValueError("bounds must satisfy low <= high in every row")
    return bounds


def _default_theta(d):
    """The start log-hyperparameters without a kernel or warm start."""
    return np.log(np.r_[np.full(d, _DEFAULT_LENGTHSCALE), _DEFAULT_SIGNAL_VAR, _DEFAULT_NOISE_VAR])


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


def _check_max_iter(max_iter):
    if not (isinstance(max_iter, (int, np.integer)) and max_iter >= 1):
        raise ValueError(f"max_iter must be a positive integer, got {max_iter!r}")
    return int(max_iter)


def _cholesky(K):
    """Lower Cholesky factor of ``K`` with jitter escalation.

    Returns ``(L, jitter)``; ``K`` is not modified.  Raises SolverError when
    even the largest jitter fails.
    """
    from scipy.linalg import lapack  # (imported on first use: ~0.2 s that most plans never need)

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


def _check_theta(theta, d, name="theta"):
    theta = np.array(theta, dtype=float).reshape(-1) if theta is not None else None
    if theta is None or theta.shape != (d + 2,):
        got = None if theta is None else theta.shape
        raise ValueError(
            f"{name} must have shape ({d + 2},) = [log lengthscales ({d}), log signal_var, "
            f"log noise_var], got {got}"
        )
    if not np.isfinite(theta[: d + 1]).all():
        raise ValueError(f"{name}: log lengthscales and log signal_var must be finite")
    if np.isnan(theta[d + 1]) or theta[d + 1] == np.inf:
        raise ValueError(f"{name}: log noise_var must be finite or -inf (zero noise)")
    return theta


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
        raise ValueError(f"d must be a positive integer, got {d!r}")
    b = np.empty((d + 2, 2))
    b[:d] = (math.log(1e-2), math.log(1e2))
    b[d] = (math.log(1e-3), math.log(1e3))
    b[d + 1] = (math.log(1e-9), 0.0)
    return b


# --------------------------------------------------------------------------
# kernel
# --------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class SEARDKernel:
    """Squared-exponential kernel with one lengthscale per input dimension.

    ``k(a, b) = signal_var * exp(-0.5 * sum_j ((a_j - b_j) / lengthscales_j)**2)``;
    ``noise_var`` is the variance of the i.i.d. observation noise, which the
    GP adds to the diagonal of the *training* covariance only.

    Parameters
    ----------
    lengthscales : array_like, shape (d,)
        Positive lengthscales (stored as a read-only float array).
    signal_var : float
        Positive prior variance of the latent function.
    noise_var : float
        Non-negative observation-noise variance.
    """

    lengthscales: np.ndarray
    signal_var: float = _DEFAULT_SIGNAL_VAR
    noise_var: float = _DEFAULT_NOISE_VAR

    def __post_init__(self):
        ls = np.array(self.lengthscales, dtype=float).reshape(-1)
        if ls.size == 0:
            raise ValueError("lengthscales must have at least one entry")
        if not (np.isfinite(ls).all() and (ls > 0).all()):
            raise ValueError(f"lengthscales must be finite and > 0, got {ls}")
        s = float(self.signal_var)
        if not (math.isfinite(s) and s > 0):
            raise ValueError(f"signal_var must be finite and > 0, got {self.signal_var!r}")
        noise = float(self.noise_var)
        if not (math.isfinite(noise) and noise >= 0):
            raise ValueError(f"noise_var must be finite and >= 0, got {self.noise_var!r}")
        ls.flags.writeable = False
        object.__setattr__(self, "lengthscales", ls)
        object.__setattr__(self, "signal_var", s)
        object.__setattr__(self, "noise_var", noise)

    def __eq__(self, other):
        if not isinstance(other, SEARDKernel):
            return NotImplemented
        return (
            np.array_equal(self.lengthscales, other.lengthscales)
            and self.signal_var == other.signal_var
            and self.noise_var == other.noise_var
        )

    def __hash__(self):
        return hash((tuple(self.lengthscales.tolist()), self.signal_var, self.noise_var))

    @property
    def n_dims(self):
        """int : Input dimension ``d``."""
        return self.lengthscales.size

    @property
    def theta(self):
        """ndarray, shape (d + 2,) : ``[log lengthscales, log signal_var, log noise_var]``.

        ``log noise_var`` is ``-inf`` for a noise-free kernel.
        """
        with np.errstate(divide="ignore"):
            return np.concatenate(
                [np.log(self.lengthscales), [math.log(self.signal_var)], np.log([self.noise_var])]
            )

    @classmethod
    def from_theta(cls, theta):
        """Build a kernel from log-hyperparameters.

        Parameters
        ----------
        theta : array_like, shape (d + 2,)
            ``[log lengthscales (d), log signal_var, log noise_var]``.

        Returns
        -------
        SEARDKernel
        """
        theta = np.asarray(theta, dtype=float).reshape(-1)
        if theta.size < 3:
            raise ValueError(f"theta must have length d + 2 >= 3, got {theta.size}")
        theta = _check_theta(theta, theta.size - 2)
        return cls(np.exp(theta[:-2]), math.exp(theta[-2]), math.exp(theta[-1]))

    def __call__(self, A, B=None):
        """Noise-free kernel matrix.

        Parameters
        ----------
        A : array_like, shape (n, d)
        B : array_like, shape (m, d), optional
            Defaults to ``A``.  Observation noise is never added.

        Returns
        -------
        K : ndarray, shape (n, m)
        """
        d = self.n_dims
        A = _as_matrix(A, "A", d)
        B = A if B is None else _as_matrix(B, "B", d)
        inv_ls = 1.0 / self.lengthscales
        # scaled inputs, transposed so each dimension is a contiguous row
        AT = A.T * inv_ls[:, None]
        BT = AT if B is A else B.T * inv_ls[:, None]
        K = np.exp(-0.5 * _sqdist(np.ascontiguousarray(AT), np.ascontiguousarray(BT)))
        K *= self.signal_var
        return K

    def diag(self, A):
        """Diagonal of ``k(A, A)`` (noise-free).

        Parameters
        ----------
        A : array_like, shape (n, d)

        Returns
        -------
        ndarray, shape (n,)
        """
        A = _as_matrix(A, "A", self.n_dims)
        return np.full(A.shape[0], self.signal_var)


# --------------------------------------------------------------------------
# Gaussian process
# --------------------------------------------------------------------------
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
            raise ValueError(f"kernel must be a SEARDKernel or None, got {type(kernel).__name__}")
        self.kernel = kernel
        self.normalize_y = bool(normalize_y)
        self._fitted = False

    # ---------------------------------------------------------------- data
    def _set_data(self, X, Y):
        X = _as_matrix(X, "X")
        Y = np.asarray(Y, dtype=float)
        if Y.ndim not in (1, 2):
            raise ValueError(f"Y must have shape (n,) or (n, q), got shape {Y.shape}")
        if Y.shape[0] != X.shape[0]:
            raise ValueError(f"X and Y must have the same number of rows, got {X.shape[0]} and {Y.shape[0]}")
        if Y.ndim == 2 and Y.shape[1] == 0:
            raise ValueError("Y must have at least one output column")
        if not np.isfinite(Y).all():
            raise ValueError("Y contains NaN or infinite values")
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
            Linv, _ = lapack.dtrtri(L, lower=1)  # (dpotri is ~5x slower at n=20)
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
            about 10x cheaper on cBOT's ~10-point windows and as good there
            (bench/RESULTS.md, section 10); L-BFGS-B, whose first step
            explores further, is the more robust choice for large or badly
            scaled problems.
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
            raise ValueError(f"optimize must be None, 'lbfgs', 'bfgs' or 'grid', got {optimize!r}")
        self._fitted = False  # a refit that fails leaves the model unfitted, not stale
        self._set_data(X, Y)
        d = self._d
        if warm_start is not None:
            theta0 = _check_theta(warm_start, d, "warm_start")
        elif self.kernel is not None:
            if self.kernel.n_dims != d:
                raise ValueError(
                    f"kernel has {self.kernel.n_dims} lengthscales but X has {d} columns"
                )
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

        from scipy.optimize import minimize  # (imported on first use: ~0.2 s)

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
            raise ValueError(f"grid must have shape (G,) or (G, {d}), got {np.shape(grid)}")
        if not (np.isfinite(grid).all() and (grid > 0).all()):
            raise ValueError("grid lengthscales must be finite and > 0")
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
            raise RuntimeError("GaussianProcess is not fitted; call fit(X, Y) first")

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
        raise ValueError(f"Y must have shape (n, q), got shape {Y.shape}")
    n, d = X.shape
    q = Y.shape[1]
    Xs = _as_matrix(Xs, "Xs", d)
    if thetas is not None:
        thetas = np.asarray(thetas, dtype=float)
        if thetas.ndim == 1:
            thetas = np.broadcast_to(thetas, (q, thetas.size))
        if thetas.shape != (q, d + 2):
            raise ValueError(f"thetas must have shape ({q}, {d + 2}) or ({d + 2},), got {thetas.shape}")
    if optimize in (None, "bfgs") and normalize_y and not share_hyperparameters and not include_noise:
        # one GP per output, compiled (stlplan.kernels.gp): the hyperparameter steps of
        # GaussianProcess.fit(optimize="bfgs"), then the fit-and-predict at the hyperparameters, the
        # same formulas as GaussianProcess.fit/predict (tests compare them); the reference path below
        # when a covariance needs jitter
        if not np.isfinite(Y).all():
            raise ValueError("Y contains NaN or infinite values")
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


# --------------------------------------------------------------------------
# acquisition functions
# --------------------------------------------------------------------------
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
        raise ValueError(f"best must be a finite number, got {best!r}")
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
        raise ValueError(f"mu_c and sigma_c must have the same shape, got {mu_c.shape} and {sigma_c.shape}")
    if mu_c.ndim not in (1, 2):
        raise ValueError(f"mu_c must have shape (m, K) or (m,), got {mu_c.shape}")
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
        raise ValueError(f"y and c must have the same number of rows, got {y.shape[0]} and {c.shape[0]}")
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
        raise ValueError(f"objective has shape {ei.shape} but the constraints give {pof.shape}")
    return ei * pof


# --------------------------------------------------------------------------
# BLAS threads
# --------------------------------------------------------------------------
_BLAS_CONTROLLER = None  # threadpoolctl.ThreadpoolController, created on first use


@contextlib.contextmanager
def single_threaded_blas(*, rescan=False):
    """Limit BLAS to one thread (threadpoolctl) inside a ``with`` block or decorated function.

    With ``n ~ 20`` the GP works on matrices of a few hundred entries, where
    BLAS threading can only add synchronization cost.  Wrap the whole plan
    (or the planning loop), not individual GP calls::

        with single_threaded_blas():
            plan = planner.solve(problem)

        @single_threaded_blas()
        def run_plan(problem): ...

    Cost of entering and leaving: threadpoolctl finds the BLAS libraries by
    scanning every shared library loaded in the process, which costs about
    0.3-1 ms (measured: 0.25-1.0 ms on a 2-CPU Skylake VM with numpy's and
    scipy's OpenBLAS, i.e. several GP fit+predicts) -- that is what a plain
    ``threadpool_limits(1)`` pays on *every* entry.  This function scans once
    (on first use, or when ``rescan=True``) and keeps the
    ``ThreadpoolController``; later entries only get/set the thread counts,
    about 10 us per enter+exit.  Libraries loaded after the scan (e.g. a
    BLAS pulled in by a later import) are not limited unless you pass
    ``rescan=True``; numpy's and scipy's BLAS, the ones this module uses, are
    already loaded when it is imported.

    Parameters
    ----------
    rescan : bool, default False
        Rescan the loaded libraries (the ~0.3-1 ms cost) before limiting.
    """
    global _BLAS_CONTROLLER
    if _BLAS_CONTROLLER is None or rescan:
        from threadpoolctl import ThreadpoolController

        _BLAS_CONTROLLER = ThreadpoolController()
    limiter = _BLAS_CONTROLLER.limit(limits=1, user_api="blas")
    try:
        yield
    finally:
        limiter.restore_original_limits()
