"""A spec's pairwise requirements (:class:`PairRule`) and their violations (:func:`rule_conflicts`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..geometry import pair_clearance, path_speed
from ..model import Scenario
from .conflict import Conflict
from .grid import _txy

__all__ = ["PairRule", "rule_conflicts"]


@dataclass(frozen=True)
class PairRule:
    """A spec's pairwise requirement: ``pair_clearance(p_i, p_j) > margin`` during ``[t_s, t_e]``.

    Built from ``G[a,b](dist_inf(i, j) > d)``, ``G[a,b](dist2(i, j) > d)`` or
    ``G[a,b](clear(i, j) > d)`` (:func:`stlplan.planners.spec.spec_constraints`),
    with a margin that makes the footprint clearance imply the distance.
    """

    i: int
    j: int
    t_s: float
    t_e: float
    margin: float


def rule_conflicts(scenario: Scenario, trajectories: Sequence, rules: Sequence[PairRule], *,
                   involving=None) -> list[Conflict]:
    """Violations of pairwise rules by the robots' trajectories (held after their last sample).

    Checked on the ``dt`` grid of each rule's interval (plus its ends) with a
    between-samples margin of half a step of both robots' fastest speeds, so
    a trajectory pair without a conflict meets the rule at all times.
    Consecutive violating samples make one conflict; ``robustness`` is the
    least clearance beyond the rule's margin (minus the step margin).
    """
    out = []
    dt = scenario.dt
    for ru in rules:
        if involving is not None and ru.i not in involving and ru.j not in involving:
            continue
        (ti, xi), (tj, xj) = _txy(trajectories[ru.i]), _txy(trajectories[ru.j])
        t_hi = min(ru.t_e, max(ti[-1], tj[-1], ru.t_s))
        t = np.unique(np.r_[np.arange(ru.t_s, t_hi, dt), t_hi])
        P = np.stack([np.interp(t, ti, xi[:, 0]), np.interp(t, ti, xi[:, 1])], axis=1)
        Q = np.stack([np.interp(t, tj, xj[:, 0]), np.interp(t, tj, xj[:, 1])], axis=1)
        ri, rj = scenario.robots[ru.i], scenario.robots[ru.j]
        step = 0.5 * dt * (path_speed(ti, xi) + path_speed(tj, xj))
        c = pair_clearance(P, Q, ri.shape, ri.size, rj.shape, rj.size) - ru.margin - step
        bad = c <= 0.0
        if not bad.any():
            continue
        k = np.flatnonzero(np.diff(np.r_[0, bad.astype(np.int8), 0]))
        for a, b in zip(k[::2], k[1::2]):
            lo, hi = max(a - 1, 0), min(b, len(t) - 1)
            out.append(Conflict(min(ru.i, ru.j), max(ru.i, ru.j), float(t[lo]), float(t[hi]),
                                float(c[a:b].min()), ru))
    return out
