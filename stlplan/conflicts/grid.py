"""The common time grid every detector works on (:func:`common_grid`)."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from ..errors import ParameterError

__all__ = ["common_grid"]

_TIME_TOL = 1e-9


def _txy(tr) -> tuple[np.ndarray, np.ndarray]:
    """(t, xy) of a Trajectory, a LowLevelPlan or a (t, xy) pair."""
    if isinstance(tr, (tuple, list)) and len(tr) == 2:
        t, xy = tr
    else:
        t, xy = tr.t, tr.xy
    t = np.asarray(t, dtype=float).reshape(-1)
    xy = np.asarray(xy, dtype=float)
    xy = xy[:, :2] if xy.ndim == 2 else xy.reshape(-1, 2)
    if len(t) == 0 or len(t) != len(xy):
        raise ParameterError(f"trajectories: a trajectory has {len(t)} times and {len(xy)} positions (needs as many, at least one)")
    return t, xy


def common_grid(trajectories: Sequence, dt: float, *, t_end: float | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """Resample every trajectory onto one time grid.

    Parameters
    ----------
    trajectories : sequence of Trajectory, LowLevelPlan or (t, xy) pairs.
    dt : grid step in seconds (``scenario.dt``).
    t_end : last grid time (default: the latest end of any trajectory).

    Returns
    -------
    t : (n,) the grid ``k dt`` up to ``t_end``, plus any sample time of a
        trajectory that is not on it (so linear interpolation on the grid is
        exactly the trajectories' own; planners sampling on ``k dt`` add none).
    P : (N, n, 2) positions; a robot holds its last sample after its end
        (and its first before its start).
    """
    txy = [_txy(tr) for tr in trajectories]
    end = max((float(t[-1]) for t, _ in txy), default=0.0) if t_end is None else float(t_end)
    K = max(0, int(math.ceil(end / dt - 1e-9)))
    grid = dt * np.arange(K + 1)
    if grid[-1] < end - _TIME_TOL:  # pragma: no cover - ceil covers it
        grid = np.append(grid, end)
    tol = _TIME_TOL * max(1.0, dt)
    extra = []
    # a trajectory sampled at k dt, k = 0..m-1 (what the planners make) is checked with one subtraction: this
    # runs for every robot at every conflict-tree node, and np.allclose was most of the detector's time at
    # 200 robots (docs/decisions/034-scale.md)
    on = [len(t) <= len(grid) and float(np.abs(t - grid[:len(t)]).max()) <= tol for t, _ in txy]
    for (t, _), ok in zip(txy, on):
        if ok:
            continue
        k = np.rint(t / dt)
        off = np.abs(t - k * dt) > tol
        if off.any():
            extra.append(t[off & (t <= grid[-1] + _TIME_TOL)])
    if extra:
        grid = np.unique(np.concatenate([grid] + extra))
        keep = np.r_[True, np.diff(grid) > _TIME_TOL]
        grid = grid[keep]
        on = [len(t) <= len(grid) and float(np.abs(t - grid[:len(t)]).max()) <= tol for t, _ in txy]
    P = np.empty((len(txy), len(grid), 2))
    for r, (t, xy) in enumerate(txy):
        m = len(t)
        if on[r]:
            P[r, :m] = xy  # already on the grid: copy, then hold the last sample
            P[r, m:] = xy[-1]
        else:
            P[r, :, 0] = np.interp(grid, t, xy[:, 0])
            P[r, :, 1] = np.interp(grid, t, xy[:, 1])
    return grid, P
