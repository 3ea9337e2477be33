"""Incremental robustness monitor (the paper's Algorithm 2).

A :class:`Monitor` receives samples of a fixed list of signals, one step at a
time or in blocks, and answers robustness queries over the trace received so
far.  It keeps growing buffers and recomputes robustness with
:func:`stlplan.stl.robustness.robustness` lazily: only on the first query
after new samples arrived.

Robustness at step ``k`` is computed on the trace *so far*; it is final once
``k + horizon`` samples exist (see :meth:`Monitor.settled`).

Conflict detection uses the pointwise level: for
``G[0,T](dist_inf(ri, rj) - d > 0)`` the robustness of the whole formula is a
single running minimum, whereas :meth:`Monitor.pointwise` gives the
separation margin ``dist_inf(ri, rj) - d`` at every step, and
``violations(pointwise=True)`` the step intervals where the robots conflict.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
from numpy.typing import ArrayLike

from stlplan.errors import SpecError
from stlplan.stl.formula import Always, Eventually, Formula, Signal, signals as formula_signals
from stlplan.stl.robustness import _check_dt, _Evaluator, horizon_steps

__all__ = ["Monitor", "violation_intervals"]


def violation_intervals(values: ArrayLike, threshold: float = 0.0) -> list[tuple[int, int]]:
    """Maximal runs of steps where ``values < threshold``.

    Parameters
    ----------
    values : array_like, shape (n,)
    threshold : float

    Returns
    -------
    list of (int, int)
        ``[(k_start, k_end), ...]`` inclusive step indices, in increasing order.
    """
    v = np.asarray(values, dtype=float)
    if v.ndim != 1:
        raise SpecError(f"violation_intervals: expected a 1-D array, got shape {v.shape}")
    thr = float(threshold)
    if math.isnan(thr):
        raise SpecError("violation_intervals: threshold must not be NaN")
    mask = (v < thr).astype(np.int8)
    edges = np.diff(mask, prepend=np.int8(0), append=np.int8(0))
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return list(zip(starts.tolist(), ends.tolist()))


def _strip_temporal(f: Formula) -> Formula:
    while isinstance(f, (Always, Eventually)):
        f = f.child
    return f


class Monitor:
    """Incremental robustness monitor over a growing uniformly sampled trace.

    Parameters
    ----------
    formula : Formula
        Formula to monitor.
    signals : sequence of Signal or None
        Order of the signal values in :meth:`add_sample` / :meth:`add_samples`.
        Must contain every signal of ``formula`` (extra signals are allowed,
        e.g. for :meth:`pointwise` of another formula).  ``None`` means the
        signals of ``formula`` sorted by their text.
    dt : float
        Sampling period in seconds.

    Examples
    --------
    >>> from stlplan.stl import parse, Signal, Monitor
    >>> f = parse("G[0,10](dist_inf(r0, r1) - 0.5 > 0)")
    >>> mon = Monitor(f, [Signal("dist_inf", ("r0", "r1"))], dt=1.0)
    >>> mon.add_samples([[1.0], [0.2], [0.3], [2.0]])
    >>> mon.violations(pointwise=True)
    [(1, 2)]
    """

    _INITIAL_CAPACITY = 64

    def __init__(self, formula: Formula, signals: Sequence[Signal] | None, dt: float) -> None:
        if not isinstance(formula, Formula):
            raise SpecError(f"Monitor: expected a Formula, got {type(formula).__name__}")
        self.formula = formula
        self.dt = _check_dt(dt)
        used = formula_signals(formula)
        if signals is None:
            sigs = tuple(sorted(used, key=str))
        else:
            if isinstance(signals, (str, Signal)) or not isinstance(signals, Sequence):
                raise SpecError("Monitor: signals must be a list of Signal")
            sigs = tuple(signals)
            for i, s in enumerate(sigs):
                if not isinstance(s, Signal):
                    raise SpecError(f"Monitor: signals[{i}] is a {type(s).__name__}, not a Signal")
            if len(set(sigs)) != len(sigs):
                dup = next(s for i, s in enumerate(sigs) if s in sigs[:i])
                raise SpecError(f"Monitor: signal {dup} is listed twice")
            missing = used.difference(sigs)
            if missing:
                names = ", ".join(sorted(map(str, missing)))
                raise SpecError(f"Monitor: formula uses signals not in the list: {names}")
        self.signals: tuple[Signal, ...] = sigs
        self._index = {s: i for i, s in enumerate(sigs)}
        self._buf = np.empty((self._INITIAL_CAPACITY, len(sigs)))
        self._n = 0
        self._evaluator: _Evaluator | None = None
        self._horizon = horizon_steps(formula, self.dt)

    # -- feeding -------------------------------------------------------------

    def __len__(self) -> int:
        return self._n

    @property
    def n_samples(self) -> int:
        """Number of samples received so far."""
        return self._n

    def _append(self, rows: np.ndarray) -> None:
        m = rows.shape[0]
        if m == 0:
            return
        if not np.isfinite(rows).all():
            r, c = np.argwhere(~np.isfinite(rows))[0]
            raise SpecError(
                f"Monitor: value {float(rows[r, c])!r} of signal {self.signals[c]} at step {self._n + r} is not finite"
            )
        need = self._n + m
        if need > self._buf.shape[0]:
            cap = max(need, 2 * self._buf.shape[0])
            grown = np.empty((cap, self._buf.shape[1]))
            grown[: self._n] = self._buf[: self._n]
            self._buf = grown
        self._buf[self._n : need] = rows
        self._n = need
        self._evaluator = None  # recompute lazily on the next query

    def add_sample(self, values: Mapping[Signal, float] | Sequence[float] | ArrayLike) -> None:
        """Append one sample.

        Parameters
        ----------
        values : dict {Signal: float} or sequence of float, shape (n_signals,)
            A dict must hold exactly the monitor's signals; a sequence is
            aligned with :attr:`signals`.
        """
        k = len(self.signals)
        if isinstance(values, Mapping):
            row = np.empty(k)
            seen = 0
            for sig, val in values.items():
                i = self._index.get(sig)
                if i is None:
                    raise SpecError(f"Monitor.add_sample: signal {sig} is not monitored")
                row[i] = self._scalar(val, sig)
                seen += 1
            if seen != k:
                missing = [str(s) for s in self.signals if s not in values]
                raise SpecError(f"Monitor.add_sample: missing values for {', '.join(missing)}")
        else:
            try:
                row = np.array(values, dtype=float)
            except (TypeError, ValueError):
                raise SpecError("Monitor.add_sample: values must be numbers") from None
            if row.shape != (k,):
                raise SpecError(f"Monitor.add_sample: expected {k} values, got shape {row.shape}")
        self._append(row.reshape(1, k))

    @staticmethod
    def _scalar(val: object, sig: Signal) -> float:
        if isinstance(val, bool):
            raise SpecError(f"Monitor.add_sample: value of {sig} must be a number, got bool")
        try:
            return float(val)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise SpecError(f"Monitor.add_sample: value of {sig} must be a number") from None

    def add_samples(self, values: ArrayLike) -> None:
        """Append a block of samples.

        Parameters
        ----------
        values : array_like, shape (m, n_signals)
            Row ``i`` is the sample at step ``n_samples + i``; columns follow
            :attr:`signals`.
        """
        try:
            rows = np.array(values, dtype=float)
        except (TypeError, ValueError):
            raise SpecError("Monitor.add_samples: values must be numbers") from None
        k = len(self.signals)
        if rows.ndim != 2 or rows.shape[1] != k:
            raise SpecError(f"Monitor.add_samples: expected shape (m, {k}), got {rows.shape}")
        self._append(rows)

    # -- queries -------------------------------------------------------------

    def _eval(self, f: Formula) -> np.ndarray:
        if self._n == 0:
            return np.empty(0)
        if self._evaluator is None:
            buf = self._buf
            index = self._index
            n = self._n
            self._evaluator = _Evaluator(lambda s: buf[:n, index[s]], n, self.dt)
        return self._evaluator(f).copy()

    def robustness(self) -> np.ndarray:
        """Robustness of the formula at every step received so far.

        Returns
        -------
        ndarray, shape (n_samples,)
        """
        return self._eval(self.formula)

    def robustness_at(self, k: int) -> float:
        """Robustness of the formula at step ``k`` (negative counts from the end).

        Parameters
        ----------
        k : int

        Returns
        -------
        float
        """
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
            raise SpecError(f"Monitor.robustness_at: step must be an integer, got {type(k).__name__}")
        if not -self._n <= k < self._n:
            raise SpecError(f"Monitor.robustness_at: step {k} is outside the {self._n} samples received")
        return float(self.robustness()[k])

    def pointwise(self, subformula: Formula | None = None) -> np.ndarray:
        """Robustness of a subformula at every step (e.g. the predicate level).

        Parameters
        ----------
        subformula : Formula or None
            Any formula over the monitored signals.  ``None`` means the
            monitored formula with its leading ``G``/``F`` operators removed,
            e.g. ``dist_inf(ri, rj) - d >= 0`` for ``G[0,T](dist_inf(ri, rj) - d > 0)``.

        Returns
        -------
        ndarray, shape (n_samples,)
        """
        f = _strip_temporal(self.formula) if subformula is None else subformula
        if not isinstance(f, Formula):
            raise SpecError(f"Monitor.pointwise: expected a Formula, got {type(f).__name__}")
        missing = formula_signals(f).difference(self.signals)
        if missing:
            names = ", ".join(sorted(map(str, missing)))
            raise SpecError(f"Monitor.pointwise: signals not monitored: {names}")
        return self._eval(f)

    def violations(
        self,
        threshold: float = 0.0,
        *,
        pointwise: bool = False,
        subformula: Formula | None = None,
    ) -> list[tuple[int, int]]:
        """Maximal step intervals where robustness is below ``threshold``.

        Parameters
        ----------
        threshold : float
        pointwise : bool
            Use :meth:`pointwise` (the leading ``G``/``F`` removed) instead of
            the robustness of the whole formula.
        subformula : Formula or None
            Use the robustness of this formula (implies ``pointwise``).

        Returns
        -------
        list of (int, int)
            ``[(k_start, k_end), ...]`` inclusive step indices.
        """
        if subformula is not None or pointwise:
            values = self.pointwise(subformula)
        else:
            values = self.robustness()
        return violation_intervals(values, threshold)

    def settled(self) -> int:
        """Number of leading steps whose robustness can no longer change.

        Returns
        -------
        int
            Steps ``0 .. settled()-1`` are final: their windows are complete.
            0 when the formula has an unbounded operator.
        """
        if math.isinf(self._horizon):
            return 0
        return max(0, self._n - int(self._horizon))
