"""Space-time leads: a coarse path through moving constraints that a low-level planner tracks.

A low-level planner replanned by K-CBS or prioritized planning must thread a
robot through other robots' moving footprints; a static cost-to-go field
(:mod:`stlplan.costtogo`) sends it straight at them, and the sampling-based
search then has to discover waiting and yielding by backtracking. A *lead*
(the discrete guide of Syclop, Plaku, Kavraki & Vardi 2010, here in space and
time) gives it that timing up front.

The lead is computed on a grid of cells ``h`` (default 0.2 m) and time layers
``tau`` (default 0.25 s) by forward reachability: layer 0 is the start cell;
layer ``k`` is the previous layer dilated by one cell in each direction (the
robot moves at most one cell per layer, or stays), minus the cells blocked by
static obstacles (the footprint's clearance, as the cost-to-go grid) and by
every time-indexed constraint active around ``t_k`` (a box of half-width
``s_ego + s_other + margin + need + v tau / 2`` around the cell centres,
inf-norm: the other footprint moves at most ``v tau / 2`` within half a
layer). The sweep stops at the first
layer that reaches the goal cell at or after the time from which the goal
spot stays free for good (``park_time``); walking back through the stored
layers, each step picks the predecessor cell with the smallest cost-to-go to
the goal (so the lead advances as early as it can and waits where it must).
Layers use numpy slicing only; a lead over 30 m with 49 constraints costs
about 10-30 ms.

The lead is optimistic (it ignores the unicycle's turning and acceleration
limits and checks only at layer instants), so it is a *cost*, never a
constraint: cBOT adds ``track_weight * ||p - lead(t)||`` to its objective,
and every extension is still checked exactly against all constraints.
"""

from __future__ import annotations

import math

import numpy as np

from .constraints import ConstraintSet
from .costtogo import CostToGo, _free_mask
from .scenario import Robot, Scenario

__all__ = ["SpaceTimeLead", "park_time"]


def park_time(cons: ConstraintSet, p: np.ndarray, shape: str, size: float, dt: float, need: float,
              t0: float = 0.0) -> float:
    """Earliest time >= t0 from which a footprint resting at ``p`` keeps clearance > ``need`` for good.

    ``inf`` when a constraint holds its last sample (``t_e = inf``) on that spot."""
    if not cons.items:
        return t0
    t_last = max(max(float(c.t[-1]), c.t_e if math.isfinite(c.t_e) else float(c.t[-1]), c.t_s) for c in cons.items)
    k1 = int(math.ceil(max(t_last, t0) / dt)) + 1
    t = dt * np.arange(k1 + 1)
    c = cons.clearance_grid(np.broadcast_to(np.asarray(p, float), (1, len(t), 2)), t, shape, size, dt=dt)[0]
    bad = np.flatnonzero(c <= need)
    if len(bad) == 0:
        return t0
    if bad[-1] >= k1:
        return math.inf
    return max(t0, float(t[bad[-1] + 1]))


def _dilate(mask: np.ndarray) -> np.ndarray:
    """One-cell dilation (3 x 3 square), by slicing."""
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    col = out.copy()
    out[:, 1:] |= col[:, :-1]
    out[:, :-1] |= col[:, 1:]
    return out


class SpaceTimeLead:
    """A lead: positions at the layer times ``t0 + k tau`` (module docstring); ``at(t)`` interpolates.

    Build with :meth:`build`, which returns None when no lead exists on the grid.
    """

    def __init__(self, t: np.ndarray, xy: np.ndarray, arrival: float):
        self.t, self.xy, self.arrival = t, xy, arrival

    def at(self, t) -> np.ndarray:
        """Lead position(s) at time(s) t (held before the first and after the last layer)."""
        t = np.asarray(t, float)
        return np.stack([np.interp(t, self.t, self.xy[:, 0]), np.interp(t, self.t, self.xy[:, 1])], axis=-1)

    @classmethod
    def build(cls, scenario: Scenario, robot: Robot, cons: ConstraintSet, p0, t0: float, *,
              field: CostToGo, need: float, v_max: float, margin: float = 0.0, h: float = 0.2,
              tau: float = 0.25, horizon: float | None = None) -> "SpaceTimeLead | None":
        """Forward reachability from ``p0`` at ``t0`` to the goal (module docstring).

        ``need``: clearance the parked robot needs to constraints (as the
        planner checks it); ``field``: the robot's cost-to-go, which orders
        the walk back.
        """
        horizon = scenario.horizon if horizon is None else horizon
        goal = robot.goal_xy
        t_park = park_time(cons, goal, robot.shape, robot.size, scenario.dt, need, t0)
        if not math.isfinite(t_park) or t_park > horizon:
            return None
        xmin, ymin, xmax, ymax = map(float, scenario.bounds)
        nx = max(1, int(math.ceil((xmax - xmin) / h)))
        ny = max(1, int(math.ceil((ymax - ymin) / h)))
        gx = xmin + h * (np.arange(nx) + 0.5)
        gy = ymin + h * (np.arange(ny) + 0.5)
        free = _free_mask(scenario, robot.shape, robot.size, margin, h, gx, gy) if scenario.obstacles \
            else _bounds_free(gx, gy, (xmin, ymin, xmax, ymax), robot.size + scenario.epsilon + margin)

        def cell(p):
            return (min(nx - 1, max(0, int((p[0] - xmin) / h))), min(ny - 1, max(0, int((p[1] - ymin) / h))))

        si, sj = cell(p0)
        gi, gj = cell(goal)
        # constraints sampled at the layer times, grouped as ConstraintSet does it
        K = int(math.floor((horizon - t0) / tau + 1e-9))
        if K < 1:
            return None
        tl = t0 + tau * np.arange(K + 1)
        items = cons.items
        if items:
            Q = np.stack([c.position(tl) for c in items])  # (C, K+1, 2)
            ts = np.array([c.t_s for c in items])[:, None]
            te = np.array([c.t_e for c in items])[:, None]
            act = (tl[None] + 0.5 * tau >= ts) & (tl[None] - 0.5 * tau <= te)
            w = (robot.size + np.array([c.size for c in items]) + np.array([c.margin for c in items])
                 + need + 0.5 * v_max * tau)
            # cell index ranges covered by each box (inclusive), (C, K+1)
            ilo = np.clip(np.ceil((Q[..., 0] - w[:, None] - xmin) / h - 0.5), 0, nx).astype(np.intp)
            ihi = np.clip(np.floor((Q[..., 0] + w[:, None] - xmin) / h - 0.5), -1, nx - 1).astype(np.intp)
            jlo = np.clip(np.ceil((Q[..., 1] - w[:, None] - ymin) / h - 0.5), 0, ny).astype(np.intp)
            jhi = np.clip(np.floor((Q[..., 1] + w[:, None] - ymin) / h - 0.5), -1, ny - 1).astype(np.intp)
            act &= (ihi >= ilo) & (jhi >= jlo)
        layers = []
        R = np.zeros((nx, ny), bool)
        R[si, sj] = True
        layers.append(R)
        arrive = -1
        for k in range(1, K + 1):
            R = _dilate(R) & free
            if items:
                # a cell must be clear at this layer and the one before (the move between them)
                for kk in (k - 1, k):
                    for c in np.flatnonzero(act[:, kk]):
                        R[ilo[c, kk]:ihi[c, kk] + 1, jlo[c, kk]:jhi[c, kk] + 1] = False
            if not R.any():
                return None
            layers.append(R)
            if R[gi, gj] and tl[k] >= t_park - 1e-9:
                arrive = k
                break
        if arrive < 0:
            return None
        # walk back: the predecessor (3 x 3 neighbourhood, stay included) nearest the goal by cost-to-go
        cx = gx[:, None] * np.ones(ny)[None]
        cy = np.ones(nx)[:, None] * gy[None]
        F = field(np.stack([cx, cy], axis=-1))
        path = [(gi, gj)]
        i, j = gi, gj
        for k in range(arrive - 1, -1, -1):
            L = layers[k]
            i0, i1, j0, j1 = max(0, i - 1), min(nx, i + 2), max(0, j - 1), min(ny, j + 2)
            sub = L[i0:i1, j0:j1]
            if not sub.any():  # cannot happen: layer k+1 was dilated from layer k
                return None
            cost = np.where(sub, F[i0:i1, j0:j1], np.inf)
            if sub[i - i0, j - j0]:
                cost[i - i0, j - j0] -= 1e-3 * h  # ties: stay
            a, b = np.unravel_index(int(np.argmin(cost)), cost.shape)
            i, j = i0 + int(a), j0 + int(b)
            path.append((i, j))
        path = np.array(path[::-1])
        xy = np.column_stack([gx[path[:, 0]], gy[path[:, 1]]])
        xy[0] = np.asarray(p0, float)
        xy[-1] = goal
        return cls(tl[:arrive + 1], xy, float(tl[arrive]))


def _bounds_free(gx, gy, bounds, clear) -> np.ndarray:
    x0, y0, x1, y1 = bounds
    fx = (gx - x0 > clear) & (x1 - gx > clear)
    fy = (gy - y0 > clear) & (y1 - gy > clear)
    return fx[:, None] & fy[None, :]
