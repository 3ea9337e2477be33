"""The monitor path: one pair's conflicts from the STL monitor (Algorithm 2)."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import ParameterError
from ..geometry import pair_clearance
from ..model import Scenario
from .conflict import MODES, Conflict
from .grid import common_grid
from .grouping import _pair_elements_1, _runs
from .pairs import pair_safety_formula

__all__ = ["stl_pair_conflicts"]


def stl_pair_conflicts(scenario: Scenario, trajectories: Sequence | None = None, i: int = 0, j: int = 1, *,
                       mode: str = "stl", between: bool = True,
                       grid: tuple[np.ndarray, np.ndarray] | None = None) -> list[Conflict]:
    """Conflicts of one pair by the STL monitor (Algorithm 2).

    The monitor of :func:`pair_safety_formula` is fed the state
    ``[t, p_i(t), p_j(t)]`` (and ``clear(i, j)`` for non-box pairs) one
    sample at a time; its pointwise robustness ``mu`` gives the conflicts
    (``Monitor.violations(pointwise=True)`` intervals, refined between
    samples as in the module docstring).

    Parameters
    ----------
    scenario : Scenario (robots, dt, epsilon).
    trajectories : all robots' trajectories (or pass ``grid``).
    i, j : robot indices.
    grid : ``common_grid(...)`` already computed.
    """
    from ..stl.monitor import Monitor

    if mode not in MODES:
        raise ParameterError(f"mode: must be one of {MODES}, got {mode!r}")
    t, P = grid if grid is not None else common_grid(trajectories, scenario.dt)
    if i > j:
        i, j = j, i
    ri, rj = scenario.robots[i], scenario.robots[j]
    eps = scenario.epsilon
    formula, sigs = pair_safety_formula(ri, rj, eps, float(t[-1]))
    mon = Monitor(formula, sigs, dt=scenario.dt)
    clear = None
    if len(sigs) == 6:
        clear = pair_clearance(P[i], P[j], ri.shape, ri.size, rj.shape, rj.size)
    for k in range(len(t)):
        row = [t[k], P[i, k, 0], P[i, k, 1], P[j, k, 0], P[j, k, 1]]
        if clear is not None:
            row.append(clear[k])
        mon.add_sample(row)
    mu = mon.pointwise()
    if mode == "stl" and not between and not mon.violations(0.0, pointwise=True):
        return []
    g, v = _pair_elements_1(mu, P[i], P[j], scenario.robots, i, j, eps, mode, between)
    N = len(scenario.robots)
    return _runs(np.full(len(g), i * N + j), g, v, t, N)
