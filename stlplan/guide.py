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
Layers are bit sets (each grid row packed into 64-bit words, so a move in
one direction is a row offset and a one-bit shift) swept by compiled
kernels (:mod:`stlplan.kernels.lead`); the blocked cells of a layer
are painted once per constraint set, the first time a sweep needs them.

That walk gives the *early* lead: it advances wherever it can, and when an
oncoming robot takes the cell it pressed into it steps back and forth. Two
options make leads a unicycle can follow (``omega_max`` = 0.7 rad/s: a
half-turn takes 4.5 s, and it has no reverse gear):

* ``shape="short"``: the walk with the fewest moves (a move to any of the 8
  neighbours costs 1, staying 0) among those that reach the goal at the
  earliest layer, or up to ``slack`` seconds later. The *tube* (cells of
  each layer from which the goal is still reachable in time) comes from a
  backward sweep of the bit sets; the moves to go from a min-plus backward
  sweep over the tube's cells (:func:`_shortest_walk`); the
  forward walk keeps its direction on ties. It waits instead of dithering.
* ``retreat``: a move may raise the cost-to-go by at most that many metres
  (sideways is fine, backing off is not). Such a lead is used when it
  arrives at most ``retreat_wait`` seconds after the unrestricted one
  (whose sweep comes first and bounds it), else the unrestricted one:
  backing into a pocket is sometimes the only way.

The compiled bit-set sweeps make a lead several times cheaper than numpy
slicing on boolean grids (docs/decisions/015-compiled-kernels.md); cBOT
uses the short, non-retreating lead in crowded calls only
(``CBOTParams.crowd``, docs/decisions/010-crowded-low-level-calls.md).

The lead is optimistic (it ignores the unicycle's turning and acceleration
limits and checks only at layer instants), so it is a *cost*, never a
constraint: cBOT adds ``track_weight * ||p - lead(t)||`` to its objective,
and every extension is still checked exactly against all constraints.
"""

from __future__ import annotations

import math

import numpy as np

from . import kernels
from .constraints import ConstraintSet
from .costtogo import CostToGo, free_mask
from .errors import ParameterError
from .model import Robot, Scenario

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
              tau: float = 0.25, hold: float = 0.0, horizon: float | None = None, shape: str = "early",
              slack: float = 0.0, retreat: float = math.inf, retreat_wait: float = 10.0) -> "SpaceTimeLead | None":
        """Forward reachability from ``p0`` at ``t0`` to the goal (module docstring).

        ``need``: clearance the parked robot needs to constraints (as the
        planner checks it); ``field``: the robot's cost-to-go, which orders
        the walk back; ``hold``: seconds the lead stays in the start cell
        (a unicycle at rest must turn and speed up before it can follow),
        dropped when no lead exists with it.
        ``shape``: ``"early"`` (walk back from the goal, each step to the
        predecessor nearest the goal: the lead advances as early as it can)
        or ``"short"`` (the walk with the fewest moves, arriving up to
        ``slack`` seconds after the earliest arrival: it waits instead of
        advancing into a spot it must leave again).
        ``retreat``: a move may raise the cost-to-go by at most this much (m)
        (a lead that does not back off, which a unicycle without reverse
        gear can follow); such a lead is used when it arrives at most
        ``retreat_wait`` seconds after the unrestricted one, else the
        unrestricted lead.
        Layers sit at the absolute times ``m tau``; the blocked cells of each
        layer are computed once per constraint set (cached on it), so leads
        from other nodes of the same search cost only their sweep.
        """
        if shape not in ("early", "short"):
            raise ParameterError(f"shape: must be 'early' or 'short', got {shape!r}")
        setup = _setup(scenario, robot, cons, p0, t0, field, need, v_max, margin, h, tau, horizon, shape, slack)
        if setup is None:
            return None
        grid, start, goal, m0, t_park, extra = setup

        def sweep(M, allow):  # holding may be what made it impossible: then leave at once
            for hh in ((hold, 0.0) if hold > 0.0 else (0.0,)):
                layers = grid.sweep(start, goal, m0, M, hh, t_park, allow, extra)
                if layers is not None:
                    return layers
            return None

        layers = sweep(grid.M, None)
        if layers is None:
            return None
        allow = grid.allow(retreat)
        if allow is not None:
            kept = sweep(min(grid.M, m0 + len(layers) - 1 + int(math.ceil(retreat_wait / tau))), allow)
            if kept is not None:
                layers = kept
            else:
                allow = None
        if shape == "short":
            path = _shortest_walk(layers, start, goal, allow, ny=len(grid.gy))
        else:
            path = grid.walk_back(layers, goal, allow)
        t, xy = grid.points(path, p0, t0, m0)
        return cls(t, xy, float(t[-1]))


def _setup(scenario, robot, cons, p0, t0, field, need, v_max, margin, h, tau, horizon, shape, slack):
    """The grid of a lead (cached on ``cons``), its start and goal cells, first layer, park time and extra
    layers of slack: ``(grid, start, goal, m0, t_park, extra)``, or None when no lead can exist (the goal
    spot never stays free within the horizon, or ``t0`` is past it)."""
    horizon = scenario.horizon if horizon is None else horizon
    grid = _LayerGrid.of(scenario, robot, cons, need, v_max, margin, h, tau, horizon, field)
    t_park = grid.park_from(t0)
    if not math.isfinite(t_park) or t_park > horizon:
        return None
    m0 = int(math.ceil(t0 / tau - 1e-9))
    if grid.M <= m0:
        return None
    extra = int(round(slack / tau)) if shape == "short" else 0
    return grid, grid.cell(p0), grid.cell(robot.goal_xy), m0, t_park, extra


_STEPS = [(di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1)]  # step s = 3 (di + 1) + (dj + 1); 4: stay


def _shift(di: int, dj: int, nx: int, ny: int):
    """(src, dst): the slices of an (nx, ny) grid such that ``dst`` is ``src`` moved by step (di, dj)."""
    src = (slice(max(0, -di), nx - max(0, di)), slice(max(0, -dj), ny - max(0, dj)))
    dst = (slice(max(0, di), nx + min(0, di)), slice(max(0, dj), ny + min(0, dj)))
    return src, dst


_NO_ALLOW = np.zeros((9, 1, 1), np.uint64)


def _shortest_walk(layers: np.ndarray, start, goal, allow=None, *, ny: int) -> np.ndarray:
    """A walk (one cell per layer) from ``start`` in the first layer to ``goal`` in the last with the fewest moves.

    ``layers``: bit-packed (n, nx, W) (:func:`stlplan.kernels.pack` of (n, nx, ny)); ``allow``: packed
    (9, nx, W) per step, or None. A move goes to one of the 8 neighbours (one cell, inf-norm) and costs 1;
    staying costs 0; every cell of the walk lies in its layer's set. The tube (cells of each layer that
    reach the goal in time) comes from a backward sweep of the bit sets; the number of moves to go is then a
    backward min-plus sweep over the tube's cells; the forward walk takes, among the optimal moves (staying
    included), an allowed one (``allow``) that keeps the last direction, else the first allowed one of
    ``_STEPS``, else any."""
    n = len(layers)
    path = np.empty((n, 2), np.int64)
    kernels.lead_shortest_walk(layers, n, int(ny), int(start[0]), int(start[1]), int(goal[0]), int(goal[1]),
                               _NO_ALLOW if allow is None else allow, allow is not None, path)
    return path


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
        self.free = free_mask(scenario, robot.shape, robot.size, margin, h, self.gx, self.gy) \
            if scenario.obstacles else _bounds_free(self.gx, self.gy, (xmin, ymin, xmax, ymax),
                                                    robot.size + scenario.epsilon + margin)
        X, Y = np.meshgrid(self.gx, self.gy, indexing="ij")
        self.F = np.ascontiguousarray(field(np.stack([X, Y], axis=-1)), dtype=float)
        self.M = int(math.floor(horizon / tau + 1e-9))
        self.freeP = kernels.pack(self.free)
        self._t_park = None
        self._blocked = None  # packed blocked cells per layer, painted by the sweeps as they need them
        self._have = np.zeros(1, bool)
        items = cons.items
        self.items = bool(items)
        self.ilo = self.ihi = self.jlo = self.jhi = np.zeros((1, 1), np.int64)
        self.act = np.zeros((1, 1), bool)
        if items:
            tl = tau * np.arange(self.M + 1)
            Q = np.stack([c.position(tl) for c in items])  # (C, M+1, 2)
            ts = np.array([c.t_s for c in items])[:, None]
            te = np.array([c.t_e for c in items])[:, None]
            act = (tl[None] + 0.5 * tau >= ts) & (tl[None] - 0.5 * tau <= te)
            w = (robot.size + np.array([c.size for c in items]) + np.array([c.margin for c in items])
                 + need + 0.5 * v_max * tau)[:, None]
            # cell index ranges (inclusive) of each box, (C, M+1)
            self.ilo = np.clip(np.ceil((Q[..., 0] - w - xmin) / h - 0.5), 0, nx).astype(np.int64)
            self.ihi = np.clip(np.floor((Q[..., 0] + w - xmin) / h - 0.5), -1, nx - 1).astype(np.int64)
            self.jlo = np.clip(np.ceil((Q[..., 1] - w - ymin) / h - 0.5), 0, ny).astype(np.int64)
            self.jhi = np.clip(np.floor((Q[..., 1] + w - ymin) / h - 0.5), -1, ny - 1).astype(np.int64)
            self.act = act & (self.ihi >= self.ilo) & (self.jhi >= self.jlo)

    def sweep(self, start, goal, m0: int, M: int, hold: float, t_park: float, allow=None, extra: int = 0):
        """The reachable cells of each layer (bit-packed, (n, nx, W)) from ``start`` at layer m0 until the
        first layer that holds ``goal`` at or after ``t_park`` (then up to ``extra`` layers more, cut after
        the last that holds it; the arrival layer is m0 + n - 1); None when no layer up to M does. Each
        layer: the previous one grown by a move (a step s only from the cells of ``allow[s]``, if given),
        minus the static and the blocked cells; while holding (up to ``hold`` s), the start cell only,
        unless it is blocked."""
        tau = self.tau
        m_hold = m0 + int(math.floor(hold / tau + 1e-9))
        layers = np.empty((max(1, M - m0 + 1),) + self.freeP.shape, np.uint64)
        if self.items and self._blocked is None:
            self._blocked = np.empty((self.M + 1,) + self.freeP.shape, np.uint64)
            self._have = np.zeros(self.M + 1, bool)
        n = kernels.lead_sweep(self.freeP, _NO_ALLOW if allow is None else allow, allow is not None,
                               self._blocked if self.items else _NO_ALLOW, self._have, self.ilo, self.ihi,
                               self.jlo, self.jhi, self.act, self.items, int(start[0]), int(start[1]),
                               int(goal[0]), int(goal[1]), int(m0), int(M), int(m_hold), float(tau),
                               float(t_park), int(extra), layers)
        return layers[:n] if n else None

    def walk_back(self, layers, goal, allow=None) -> np.ndarray:
        """From the goal in the last layer back to the first, each step to the predecessor (3 x 3, staying
        included, the step allowed by ``allow``) with the smallest cost-to-go; ties: stay."""
        n = len(layers)
        path = np.empty((n, 2), np.int64)
        kernels.lead_walk_back(layers, n, int(goal[0]), int(goal[1]), self.F, float(self.h),
                               _NO_ALLOW if allow is None else allow, allow is not None, path)
        return path

    def allow(self, retreat: float):
        """Per step s, the cells from which s raises the cost-to-go by at most ``retreat``, packed (9, nx, W)
        (None: all)."""
        if not math.isfinite(retreat):
            return None
        cache = self.__dict__.setdefault("_allow", {})
        A = cache.get(retreat)
        if A is None:
            F = np.where(np.isfinite(self.F), self.F, 1e9)
            nx, ny = F.shape
            A = np.ones((9, nx, ny), bool)
            for s, (di, dj) in enumerate(_STEPS):
                if di or dj:
                    A[s] = False
                    src, dst = _shift(di, dj, nx, ny)
                    A[s][src] = F[dst] <= F[src] + retreat
            A = cache[retreat] = kernels.pack(A)
        return A

    def points(self, path: np.ndarray, p0, t0: float, m0: int):
        """(t, xy) of a walk ``path`` (cells, one per layer from m0): cell centres at the layer times, the
        exact start ``p0`` at ``t0`` and the robot's exact goal at the end."""
        xy = np.column_stack([self.gx[path[:, 0]], self.gy[path[:, 1]]])
        xy[0] = np.asarray(p0, float)
        xy[-1] = self.robot.goal_xy
        return np.r_[t0, self.tau * np.arange(m0 + 1, m0 + len(path))], xy

    def cell(self, p):
        nx, ny = self.free.shape
        return (min(nx - 1, max(0, int((p[0] - self.x0) / self.h))),
                min(ny - 1, max(0, int((p[1] - self.y0) / self.h))))

    def park_from(self, t0: float) -> float:
        if self._t_park is None:
            r = self.robot
            self._t_park = park_time(self.cons, r.goal_xy, r.shape, r.size, self.scenario.dt, self.need)
        return max(self._t_park, t0)


def _bounds_free(gx, gy, bounds, clear) -> np.ndarray:
    x0, y0, x1, y1 = bounds
    fx = (gx - x0 > clear) & (x1 - gx > clear)
    fy = (gy - y0 > clear) & (y1 - gy > clear)
    return fx[:, None] & fy[None, :]
