"""Quantitative (space) robustness of STL formulas in discrete time.

Signals are sampled on a uniform grid ``t_k = k * dt``, ``k = 0 .. n-1``.
:func:`robustness` returns ``rho(formula, t_k)`` for every ``k`` at once.

Semantics (``docs/STL.md`` has the full reference):

* predicate ``sum c_i s_i + c0 >= 0``: its left-hand side; ``>`` is ``>=``;
* ``true`` / ``false``: ``+inf`` / ``-inf``;
* ``!f``: ``-rho(f)``; ``&`` / ``|``: elementwise min / max;
  ``f -> g``: ``max(-rho(f), rho(g))``;
* ``G[a,b] f`` at ``k``: min of ``rho(f)`` over steps ``k+A .. k+B`` with
  ``A = ceil(a/dt)``, ``B = floor(b/dt)`` (a relative tolerance of ``1e-9``
  makes ``0.3/0.1`` count as 3 steps); ``F`` takes the max;
* ``f U[a,b] g`` at ``k``:
  ``max_{k' in k+[A,B]} min(rho(g, k'), min_{k'' in [k, k']} rho(f, k''))``.

The trace is finite: windows are cut at the last sample ``n-1``.  A window
that holds no sample gives the identity of its operator: ``G`` gives
``+inf``, ``F`` and ``U`` give ``-inf``.

Every temporal node costs ``O(n)`` (``G``/``F``, van Herk / Gil-Werman
sliding min/max) or ``O(n log w)`` (``U``, a sliding composition of clamp
functions), all vectorized with numpy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Callable, Union

import numpy as np
from numpy.typing import ArrayLike

from stlplan.errors import SpecError
from stlplan.stl.formula import (
    Always,
    And,
    Eventually,
    FalseF,
    Formula,
    Implies,
    Not,
    Or,
    Predicate,
    Signal,
    TrueF,
    Until,
)

__all__ = ["robustness", "robustness_at_zero", "interval_steps", "horizon_steps", "Resolver"]

#: A resolver maps a signal to its samples, an array of shape ``(n,)``; a
#: mapping ``{Signal: array}`` is accepted too.
Resolver = Union[Callable[[Signal], ArrayLike], Mapping]

_STEP_TOL = 1e-9


def interval_steps(a: float, b: float, dt: float) -> tuple[int, float]:
    """Convert a time interval in seconds to a window of sample offsets.

    Parameters
    ----------
    a, b : float
        Bounds in seconds, ``0 <= a <= b``, ``b`` may be ``inf``.
    dt : float
        Sampling period in seconds.

    Returns
    -------
    lo : int
        ``ceil(a / dt)`` (with a relative tolerance of 1e-9).
    hi : int or float
        ``floor(b / dt)`` (same tolerance), or ``math.inf``.  ``lo > hi``
        means that no sample falls in the interval.
    """
    ra = a / dt
    lo = math.ceil(ra - _STEP_TOL * max(1.0, ra))
    if math.isinf(b):
        return lo, math.inf
    rb = b / dt
    hi = math.floor(rb + _STEP_TOL * max(1.0, rb))
    return lo, hi


def _check_dt(dt: object) -> float:
    if isinstance(dt, bool) or not isinstance(dt, (int, float, np.integer, np.floating)):
        raise SpecError(f"dt: expected a number, got {type(dt).__name__}")
    fdt = float(dt)
    if not (math.isfinite(fdt) and fdt > 0.0):
        raise SpecError(f"dt: must be a positive finite number of seconds, got {fdt!r}")
    return fdt


def _check_n(n: object) -> int:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)):
        raise SpecError(f"n: expected an integer number of samples, got {type(n).__name__}")
    if n < 1:
        raise SpecError(f"n: need at least 1 sample, got {n}")
    return int(n)


def horizon_steps(formula: Formula, dt: float) -> float:
    """Number of future samples the robustness at a step depends on.

    Parameters
    ----------
    formula : Formula
    dt : float
        Sampling period in seconds.

    Returns
    -------
    float
        ``h`` such that ``rho(formula, k)`` only reads samples ``k .. k+h``;
        ``math.inf`` when an operator is unbounded.  Once ``n - 1 >= k + h``
        the value at ``k`` no longer changes as samples are appended.
    """
    dt = _check_dt(dt)

    def h(f: Formula) -> float:
        if isinstance(f, (Predicate, TrueF, FalseF)):
            return 0
        if isinstance(f, Not):
            return h(f.child)
        if isinstance(f, (And, Or)):
            return max(h(c) for c in f.children)
        if isinstance(f, Implies):
            return max(h(f.left), h(f.right))
        lo, hi = interval_steps(f.a, f.b, dt)
        if lo > hi:
            return 0
        if isinstance(f, Until):
            return hi + max(h(f.left), h(f.right))
        return hi + h(f.child)

    if not isinstance(formula, Formula):
        raise SpecError(f"horizon_steps: expected a Formula, got {type(formula).__name__}")
    return h(formula)


# ----------------------------------------------------------------------------
# Window kernels (all vectorized)
# ----------------------------------------------------------------------------


def _sliding(x: np.ndarray, w: int, ufunc: np.ufunc, pad: float) -> np.ndarray:
    """``out[k] = ufunc.reduce(x[k : k+w])`` (window cut at the end of ``x``).

    van Herk / Gil-Werman: cut ``x`` into blocks of ``w``, take prefix and
    suffix accumulations inside blocks; a window spans at most two blocks,
    so it is ``ufunc(suffix[k], prefix[k+w-1])``.  O(n) for any ``w``.

    Parameters
    ----------
    x : ndarray, shape (m,)
    w : int
        Window length, ``w >= 1``.
    ufunc : numpy.minimum or numpy.maximum
    pad : float
        Identity of ``ufunc`` (``+inf`` for min, ``-inf`` for max).

    Returns
    -------
    ndarray, shape (m,)
    """
    m = x.size
    if w <= 1 or m == 0:
        return x.copy()
    if w >= m:
        return ufunc.accumulate(x[::-1])[::-1]
    nb = -(-(m + w - 1) // w)
    y = np.full(nb * w, pad)
    y[:m] = x
    y = y.reshape(nb, w)
    prefix = ufunc.accumulate(y, axis=1).ravel()
    suffix = ufunc.accumulate(y[:, ::-1], axis=1)[:, ::-1].ravel()
    return ufunc(suffix[:m], prefix[w - 1 : w - 1 + m])


def _window(x: np.ndarray, lo: int, hi: float, ufunc: np.ufunc, pad: float) -> np.ndarray:
    """``out[k] = ufunc`` over ``x[k+lo .. min(k+hi, n-1)]``; ``pad`` if empty.

    Parameters
    ----------
    x : ndarray, shape (n,)
    lo : int
    hi : int or float (``inf``)
    ufunc : numpy.minimum or numpy.maximum
    pad : float

    Returns
    -------
    ndarray, shape (n,)
    """
    n = x.size
    out = np.full(n, pad)
    if lo > hi or lo >= n:
        return out
    m = n - lo
    w = hi - lo + 1
    if w >= m:  # every window runs to the end of the trace
        out[:m] = ufunc.accumulate(x[lo:][::-1])[::-1]
    else:
        out[:m] = _sliding(x[lo:], int(w), ufunc, pad)
    return out


def _compose(a1: np.ndarray, b1: np.ndarray, a2: np.ndarray, b2: np.ndarray):
    """Compose clamp maps: ``f1(f2(y))`` where ``f(y) = max(a, min(b, y))``.

    Returns ``(max(a1, min(b1, a2)), min(b1, b2))``.  The operation is
    associative, its identity is ``(-inf, +inf)`` and every map is idempotent.
    """
    return np.maximum(a1, np.minimum(b1, a2)), np.minimum(b1, b2)


def _scan(a: np.ndarray, b: np.ndarray, *, suffix: bool) -> tuple[np.ndarray, np.ndarray]:
    """Inclusive scan of clamp maps along the last axis (Hillis-Steele).

    ``suffix=False`` gives ``f_0 o ... o f_i``; ``suffix=True`` gives
    ``f_i o ... o f_last``.  ``O(size * log(len))`` vectorized work.

    Parameters
    ----------
    a, b : ndarray, shape (..., w)

    Returns
    -------
    (ndarray, ndarray), each of shape (..., w)
    """
    a = a.copy()
    b = b.copy()
    w = a.shape[-1]
    s = 1
    while s < w:
        na, nb = _compose(a[..., :-s], b[..., :-s], a[..., s:], b[..., s:])
        if suffix:
            a[..., :-s] = na
            b[..., :-s] = nb
        else:
            a[..., s:] = na
            b[..., s:] = nb
        s *= 2
    return a, b


def _until0(phi: np.ndarray, psi: np.ndarray, c: float) -> np.ndarray:
    """``out[m] = max_{j in [m, m+c]} min(psi[j], min(phi[m..j]))``, cut at the end.

    With ``f_j(y) = max(min(psi_j, phi_j), min(phi_j, y))`` the value is
    ``(f_m o ... o f_{m+c})(-inf)``, the ``a`` part of the composed clamp.
    Windows are composed like a van Herk sliding window (block prefix and
    suffix scans), which is valid because composition is associative and
    idempotent.

    Parameters
    ----------
    phi, psi : ndarray, shape (m,)
    c : int or float (``inf``)
        Window length minus one.

    Returns
    -------
    ndarray, shape (m,)
    """
    m = phi.size
    a = np.minimum(psi, phi)
    b = phi
    if c >= m - 1:
        sa, _ = _scan(a, b, suffix=True)
        return sa
    w = int(c) + 1
    if w == 1:
        return a
    nb = -(-(m + w - 1) // w)
    pa = np.full(nb * w, -np.inf)
    pb = np.full(nb * w, np.inf)
    pa[:m] = a
    pb[:m] = b
    pa = pa.reshape(nb, w)
    pb = pb.reshape(nb, w)
    sa, sb = _scan(pa, pb, suffix=True)
    qa, _ = _scan(pa, pb, suffix=False)
    sa = sa.ravel()[:m]
    sb = sb.ravel()[:m]
    qa = qa.ravel()[w - 1 : w - 1 + m]
    # window [m, m+w-1] = suffix(m) o prefix(m+w-1), applied to -inf
    return np.maximum(sa, np.minimum(sb, qa))


# ----------------------------------------------------------------------------
# Evaluator
# ----------------------------------------------------------------------------


class _Evaluator:
    """Bottom-up robustness of every node, memoized per formula value.

    Parameters
    ----------
    resolve : callable
        ``resolve(signal) -> array (n,)``; called once per distinct signal.
    n : int
    dt : float
    """

    def __init__(self, resolve: Resolver, n: int, dt: float) -> None:
        if isinstance(resolve, Mapping):
            resolve = resolve.__getitem__
        if not callable(resolve):
            raise SpecError(f"resolve: expected a callable, got {type(resolve).__name__}")
        self.resolve = resolve
        self.n = _check_n(n)
        self.dt = _check_dt(dt)
        self.signal_cache: dict[Signal, np.ndarray] = {}
        self.memo: dict[Formula, np.ndarray] = {}

    def signal(self, sig: Signal) -> np.ndarray:
        arr = self.signal_cache.get(sig)
        if arr is not None:
            return arr
        try:
            raw = self.resolve(sig)
        except KeyError:
            raise SpecError(f"signal {sig}: unknown to the resolver") from None
        if raw is None:
            raise SpecError(f"signal {sig}: resolver returned None")
        try:
            arr = np.array(raw, dtype=float)
        except (TypeError, ValueError):
            raise SpecError(f"signal {sig}: resolver returned a non-numeric value") from None
        if arr.shape != (self.n,):
            raise SpecError(f"signal {sig}: resolver returned shape {arr.shape}, expected ({self.n},)")
        bad = ~np.isfinite(arr)
        if bad.any():
            k = int(np.flatnonzero(bad)[0])
            raise SpecError(f"signal {sig}: value {float(arr[k])!r} at step {k} is not finite")
        arr.flags.writeable = False
        self.signal_cache[sig] = arr
        return arr

    def __call__(self, f: Formula) -> np.ndarray:
        out = self.memo.get(f)
        if out is None:
            out = self._eval(f)
            out.flags.writeable = False
            self.memo[f] = out
        return out

    def _eval(self, f: Formula) -> np.ndarray:
        n = self.n
        if isinstance(f, Predicate):
            out = np.full(n, f.const)
            for sig, c in f.coeffs:
                out += c * self.signal(sig)
            return out
        if isinstance(f, TrueF):
            return np.full(n, np.inf)
        if isinstance(f, FalseF):
            return np.full(n, -np.inf)
        if isinstance(f, Not):
            return -self(f.child)
        if isinstance(f, And):
            return np.minimum.reduce([self(c) for c in f.children])
        if isinstance(f, Or):
            return np.maximum.reduce([self(c) for c in f.children])
        if isinstance(f, Implies):
            return np.maximum(-self(f.left), self(f.right))
        if isinstance(f, (Always, Eventually)):
            lo, hi = interval_steps(f.a, f.b, self.dt)
            x = self(f.child)
            if isinstance(f, Always):
                return _window(x, lo, hi, np.minimum, np.inf)
            return _window(x, lo, hi, np.maximum, -np.inf)
        if isinstance(f, Until):
            lo, hi = interval_steps(f.a, f.b, self.dt)
            phi = self(f.left)
            psi = self(f.right)
            out = np.full(n, -np.inf)
            if lo > hi or lo >= n:
                return out
            m = n - lo
            u = _until0(phi[lo:], psi[lo:], hi - lo)
            if lo > 0:
                # left must also hold on [k, k+lo]; those windows lie inside
                u = np.minimum(u, _sliding(phi, lo + 1, np.minimum, np.inf)[:m])
            out[:m] = u
            return out
        raise SpecError(f"robustness: unsupported formula node {type(f).__name__}")


def robustness(formula: Formula, resolve: Resolver, n: int, dt: float) -> np.ndarray:
    """Robustness of ``formula`` at every sample of a finite trace.

    Parameters
    ----------
    formula : Formula
    resolve : callable or mapping
        ``resolve(signal) -> array_like (n,)``: the signal sampled at
        ``t_k = k * dt``, or a mapping ``{Signal: array_like (n,)}``.  Called
        once per distinct :class:`Signal`; values must be finite.  A
        ``KeyError`` it raises becomes a ``SpecError``.
    n : int
        Number of samples, ``n >= 1``.
    dt : float
        Sampling period in seconds, ``dt > 0``.

    Returns
    -------
    ndarray, shape (n,)
        ``rho(formula, t_k)`` for ``k = 0 .. n-1``; may hold ``+-inf`` where a
        temporal window holds no sample (see the module docstring).

    Raises
    ------
    SpecError
        Bad ``n`` / ``dt``, or a resolver result of the wrong shape, type or
        with non-finite values.
    """
    if not isinstance(formula, Formula):
        raise SpecError(f"robustness: expected a Formula, got {type(formula).__name__}")
    return _Evaluator(resolve, n, dt)(formula).copy()


def robustness_at_zero(formula: Formula, resolve: Resolver, n: int, dt: float) -> float:
    """Robustness of ``formula`` at ``t = 0``: ``robustness(...)[0]``.

    Parameters
    ----------
    formula, resolve, n, dt
        As in :func:`robustness`.

    Returns
    -------
    float
    """
    return float(robustness(formula, resolve, n, dt)[0])
