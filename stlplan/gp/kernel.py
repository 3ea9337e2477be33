"""The squared-exponential ARD kernel of the GP."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from .hyperparameters import _DEFAULT_NOISE_VAR, _DEFAULT_SIGNAL_VAR, _check_theta
from .linalg import _as_matrix, _sqdist

__all__ = ["SEARDKernel"]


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
            raise ParameterError("lengthscales: must have at least one entry")
        if not (np.isfinite(ls).all() and (ls > 0).all()):
            raise ParameterError(f"lengthscales: must be finite and > 0, got {ls}")
        s = float(self.signal_var)
        if not (math.isfinite(s) and s > 0):
            raise ParameterError(f"signal_var: must be finite and > 0, got {self.signal_var!r}")
        noise = float(self.noise_var)
        if not (math.isfinite(noise) and noise >= 0):
            raise ParameterError(f"noise_var: must be finite and >= 0, got {self.noise_var!r}")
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
            raise ParameterError(f"theta: must have length d + 2 >= 3, got {theta.size}")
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
