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
Layers use numpy slicing only; the blocked cells of a layer are computed
once per constraint set, so the first lead of a low-level call over 30 m
with 35 constraints costs about 15-35 ms and every further one (from
another node of the same search) a few ms.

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
    """A lead: positions at ``t0`` and at the layer times ``m tau`` after it (module docstring); ``at(t)``
    interpolates.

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
              tau: float = 0.25, hold: float = 0.0, horizon: float | None = None) -> "SpaceTimeLead | None":
        """Forward reachability from ``p0`` at ``t0`` to the goal (module docstring).

        ``need``: clearance the parked robot needs to constraints (as the
        planner checks it); ``field``: the robot's cost-to-go, which orders
        the walk back; ``hold``: seconds the lead stays in the start cell
        (a unicycle at rest must turn and speed up before it can follow),
        dropped when no lead exists with it.
        Layers sit at the absolute times ``m tau``; the blocked cells of each
        layer are computed once per constraint set (cached on it), so leads
        from other nodes of the same search cost only their sweep.
        """
        horizon = scenario.horizon if horizon is None else horizon
        grid = _LayerGrid.of(scenario, robot, cons, need, v_max, margin, h, tau, horizon, field)
        goal = robot.goal_xy
        t_park = grid.park_from(t0)
        if not math.isfinite(t_park) or t_park > horizon:
            return None
        nx, ny = grid.free.shape
        si, sj = grid.cell(p0)
        gi, gj = grid.cell(goal)
        m0 = int(math.ceil(t0 / tau - 1e-9))
        M = grid.M
        if M <= m0:
            return None
        layers = []
        R = np.zeros((nx, ny), bool)
        R[si, sj] = True
        layers.append(R)
        arrive = -1
        m_hold = m0 + int(math.floor(hold / tau + 1e-9))
        for m in range(m0 + 1, M + 1):
            blocked = grid.blocked(m)
            if m <= m_hold:  # holding at the start, unless the start is taken
                Rh = R if blocked is None else R & ~blocked
                if Rh.any():
                    layers.append(Rh)
                    R = Rh
                    continue
            R = _dilate(R) & grid.free
            if blocked is not None:
                R &= ~blocked
            if not R.any():
                break
            layers.append(R)
            if R[gi, gj] and m * tau >= t_park - 1e-9:
                arrive = m
                break
        if arrive < 0:
            if hold > 0.0:  # holding may be what made it impossible: try leaving at once
                return cls.build(scenario, robot, cons, p0, t0, field=field, need=need, v_max=v_max, margin=margin,
                                 h=h, tau=tau, hold=0.0, horizon=horizon)
            return None
        # walk back: the predecessor (3 x 3 neighbourhood, stay included) nearest the goal by cost-to-go
        F = grid.F
        path = [(gi, gj)]
        i, j = gi, gj
        for k in range(len(layers) - 2, -1, -1):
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
        xy = np.column_stack([grid.gx[path[:, 0]], grid.gy[path[:, 1]]])
        xy[0] = np.asarray(p0, float)
        xy[-1] = goal
        t = np.r_[t0, tau * np.arange(m0 + 1, arrive + 1)]
        return cls(t, xy, float(t[-1]))


class _LayerGrid:
    """Static free cells, cost-to-go per cell and per-layer blocked cells of one constraint set."""

    @classmethod
    def of(cls, scenario, robot, cons, need, v_max, margin, h, tau, horizon, field) -> "_LayerGrid":
        cache = cons.__dict__.setdefault("_lead_grids", {})
        key = (id(scenario), tuple(robot.goal_xy), robot.shape, robot.size, need, v_max, margin, h, tau, horizon)
        g = cache.get(key)
        if g is None or g.scenario is not scenario:
            g = cache[key] = cls(scenario, robot, cons, need, v_max, margin, h, tau, horizon, field)
        return g

    def __init__(self, scenario, robot, cons, need, v_max, margin, h, tau, horizon, field):
        self.scenario, self.robot, self.cons, self.need = scenario, robot, cons, need
        self.h, self.tau = h, tau
        xmin, ymin, xmax, ymax = map(float, scenario.bounds)
        self.x0, self.y0 = xmin, ymin
        nx = max(1, int(math.ceil((xmax - xmin) / h)))
        ny = max(1, int(math.ceil((ymax - ymin) / h)))
        self.gx = xmin + h * (np.arange(nx) + 0.5)
        self.gy = ymin + h * (np.arange(ny) + 0.5)
        self.free = _free_mask(scenario, robot.shape, robot.size, margin, h, self.gx, self.gy) \
            if scenario.obstacles else _bounds_free(self.gx, self.gy, (xmin, ymin, xmax, ymax),
                                                    robot.size + scenario.epsilon + margin)
        X, Y = np.meshgrid(self.gx, self.gy, indexing="ij")
        self.F = field(np.stack([X, Y], axis=-1))
        self.M = int(math.floor(horizon / tau + 1e-9))
        self._t_park = None
        self._blocked: dict = {}
        items = cons.items
        self.items = bool(items)
        if items:
            tl = tau * np.arange(self.M + 1)
            Q = np.stack([c.position(tl) for c in items])  # (C, M+1, 2)
            ts = np.array([c.t_s for c in items])[:, None]
            te = np.array([c.t_e for c in items])[:, None]
            act = (tl[None] + 0.5 * tau >= ts) & (tl[None] - 0.5 * tau <= te)
            w = (robot.size + np.array([c.size for c in items]) + np.array([c.margin for c in items])
                 + need + 0.5 * v_max * tau)[:, None]
            # cell index ranges (inclusive) of each box, (C, M+1)
            self.ilo = np.clip(np.ceil((Q[..., 0] - w - xmin) / h - 0.5), 0, nx).astype(np.intp)
            self.ihi = np.clip(np.floor((Q[..., 0] + w - xmin) / h - 0.5), -1, nx - 1).astype(np.intp)
            self.jlo = np.clip(np.ceil((Q[..., 1] - w - ymin) / h - 0.5), 0, ny).astype(np.intp)
            self.jhi = np.clip(np.floor((Q[..., 1] + w - ymin) / h - 0.5), -1, ny - 1).astype(np.intp)
            self.act = act & (self.ihi >= self.ilo) & (self.jhi >= self.jlo)

    def cell(self, p):
        nx, ny = self.free.shape
        return (min(nx - 1, max(0, int((p[0] - self.x0) / self.h))),
                min(ny - 1, max(0, int((p[1] - self.y0) / self.h))))

    def park_from(self, t0: float) -> float:
        if self._t_park is None:
            r = self.robot
            self._t_park = park_time(self.cons, r.goal_xy, r.shape, r.size, self.scenario.dt, self.need)
        return max(self._t_park, t0)

    def blocked(self, m: int):
        """Cells blocked at layer m or m - 1 (the move between them), or None when nothing is."""
        if not self.items:
            return None
        hit = self._blocked.get(m)
        if hit is None:
            B = np.zeros(self.free.shape, bool)
            for mm in (m - 1, m):
                for c in np.flatnonzero(self.act[:, mm]):
                    B[self.ilo[c, mm]:self.ihi[c, mm] + 1, self.jlo[c, mm]:self.jhi[c, mm] + 1] = True
            hit = self._blocked[m] = B
        return hit


def _bounds_free(gx, gy, bounds, clear) -> np.ndarray:
    x0, y0, x1, y1 = bounds
    fx = (gx - x0 > clear) & (x1 - gx > clear)
    fy = (gy - y0 > clear) & (y1 - gy > clear)
    return fx[:, None] & fy[None, :]
