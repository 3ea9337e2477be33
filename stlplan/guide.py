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

That walk gives the *early* lead: it advances wherever it can, and when an
oncoming robot takes the cell it pressed into it steps back and forth. Two
options make leads a unicycle can follow (``omega_max`` = 0.7 rad/s: a
half-turn takes 4.5 s, and it has no reverse gear):

* ``shape="short"``: the walk with the fewest moves (a move to any of the 8
  neighbours costs 1, staying 0) among those that reach the goal at the
  earliest layer, or up to ``slack`` seconds later. The *tube* (cells of
  each layer from which the goal is still reachable in time) comes from a
  boolean backward sweep; the moves to go from a min-plus backward sweep
  over the tube's bounding box of each layer (:func:`_shortest_walk`); the
  forward walk keeps its direction on ties. It waits instead of dithering.
* ``retreat``: a move may raise the cost-to-go by at most that many metres
  (sideways is fine, backing off is not). Such a lead is used when it
  arrives at most ``retreat_wait`` seconds after the unrestricted one
  (whose sweep comes first and bounds it), else the unrestricted one:
  backing into a pocket is sometimes the only way.

In calls of a 50-robot cross-hall (35-48 constraints) a short,
non-retreating lead costs about 6-20 ms (the early one about 6 ms); cBOT
uses it in crowded calls only (``CBOTParams.crowd``).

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
            raise ValueError(f"shape must be 'early' or 'short', got {shape!r}")
        horizon = scenario.horizon if horizon is None else horizon
        grid = _LayerGrid.of(scenario, robot, cons, need, v_max, margin, h, tau, horizon, field)
        t_park = grid.park_from(t0)
        if not math.isfinite(t_park) or t_park > horizon:
            return None
        start, goal = grid.cell(p0), grid.cell(robot.goal_xy)
        m0 = int(math.ceil(t0 / tau - 1e-9))
        if grid.M <= m0:
            return None
        extra = int(round(slack / tau)) if shape == "short" else 0

        def sweep(M, grow):  # holding may be what made it impossible: then leave at once
            for hh in ((hold, 0.0) if hold > 0.0 else (0.0,)):
                layers = grid.sweep(start, goal, m0, M, hh, t_park, grow, extra)
                if layers is not None:
                    return layers
            return None

        layers = sweep(grid.M, _dilate)
        if layers is None:
            return None
        allow = grid.allow(retreat)
        if allow is not None:
            kept = sweep(min(grid.M, m0 + len(layers) - 1 + int(math.ceil(retreat_wait / tau))),
                         lambda X: _grow(X, allow))
            if kept is not None:
                layers = kept
            else:
                allow = None
        if shape == "short":
            path = _shortest_walk(layers, start, goal, allow)
        else:
            path = grid.walk_back(layers, goal, allow)
        xy = np.column_stack([grid.gx[path[:, 0]], grid.gy[path[:, 1]]])
        xy[0] = np.asarray(p0, float)
        xy[-1] = robot.goal_xy
        t = np.r_[t0, tau * np.arange(m0 + 1, m0 + len(layers))]
        return cls(t, xy, float(t[-1]))


_STEPS = [(di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1)]


def _shift(di: int, dj: int, nx: int, ny: int):
    """(src, dst): the slices of an (nx, ny) grid such that ``dst`` is ``src`` moved by step (di, dj)."""
    src = (slice(max(0, -di), nx - max(0, di)), slice(max(0, -dj), ny - max(0, dj)))
    dst = (slice(max(0, di), nx + min(0, di)), slice(max(0, dj), ny + min(0, dj)))
    return src, dst


def _grow(mask: np.ndarray, allow: dict) -> np.ndarray:
    """One layer's moves: stay, or step s from the cells where ``allow[s]`` permits it."""
    out = mask.copy()
    for (di, dj), A in allow.items():
        src, dst = _shift(di, dj, *mask.shape)
        out[dst] |= (mask & A)[src]
    return out


def _min3(A: np.ndarray) -> np.ndarray:
    """3 x 3 minimum filter (edges: the cells that exist), by slicing."""
    B = A.copy()
    np.minimum(B[1:], A[:-1], out=B[1:])
    np.minimum(B[:-1], A[1:], out=B[:-1])
    C = B.copy()
    np.minimum(C[:, 1:], B[:, :-1], out=C[:, 1:])
    np.minimum(C[:, :-1], B[:, 1:], out=C[:, :-1])
    return C


def _shortest_walk(layers, start, goal, allow=None) -> np.ndarray:
    """A walk (one cell per layer) from ``start`` in the first layer to ``goal`` in the last with the fewest moves.

    A move goes to one of the 8 neighbours (one cell, inf-norm) and costs 1; staying costs 0; every cell of
    the walk lies in its layer's set. The tube (cells of each layer that reach the goal in time) comes from a
    boolean backward sweep; the number of moves to go is then a backward min-plus sweep over the tube's
    bounding box of each layer; the forward walk takes, among the optimal moves (staying included), an
    allowed one (``allow``) that keeps the last direction, else the first allowed one of ``_STEPS``, else any."""
    nx, ny = layers[0].shape
    n = len(layers)
    # the tube and its boxes, each layer's computed on the next layer's box grown by one cell
    big = np.float32(1e9)
    D = [None] * n  # per layer: (i0, i1, j0, j1, moves to go on that box, big outside the tube)
    D[-1] = (goal[0], goal[0] + 1, goal[1], goal[1] + 1, np.zeros((1, 1), np.float32))
    Tn = np.ones((1, 1), bool)  # the next layer's tube on its box
    for k in range(n - 2, -1, -1):
        p0, p1, q0, q1, V = D[k + 1]
        a0, a1, b0, b1 = max(0, p0 - 1), min(nx, p1 + 1), max(0, q0 - 1), min(ny, q1 + 1)
        G = np.zeros((a1 - a0, b1 - b0), bool)
        G[p0 - a0:p1 - a0, q0 - b0:q1 - b0] = Tn
        T = _dilate(G) & layers[k][a0:a1, b0:b1]
        ii = np.flatnonzero(T.any(axis=1))
        jj = np.flatnonzero(T.any(axis=0))
        if not len(ii):  # cannot happen: every layer's set was grown from the one before
            return np.array([start] * n)
        i0, i1, j0, j1 = a0 + int(ii[0]), a0 + int(ii[-1]) + 1, b0 + int(jj[0]), b0 + int(jj[-1]) + 1
        W = np.full((a1 - a0, b1 - b0), big, np.float32)
        W[p0 - a0:p1 - a0, q0 - b0:q1 - b0] = V
        M = _min3(W) + 1.0
        np.minimum(M, W, out=M)
        Tn = T[i0 - a0:i1 - a0, j0 - b0:j1 - b0]
        M = M[i0 - a0:i1 - a0, j0 - b0:j1 - b0]
        M[~Tn] = big
        D[k] = (i0, i1, j0, j1, M)

    def val(k, i, j):
        i0, i1, j0, j1, V = D[k]
        return V[i - i0, j - j0] if (i0 <= i < i1 and j0 <= j < j1) else big

    i, j = start
    path = [(i, j)]
    last = (0, 0)
    for k in range(1, n):
        here = val(k - 1, i, j)
        best, score = None, None
        for s in _STEPS:
            a, b = i + s[0], j + s[1]
            v = val(k, a, b) + (0.0 if s == (0, 0) else 1.0)
            if v > here + 1e-3:
                continue
            sc = (0 if (allow is None or s == (0, 0) or allow[s][i, j]) else 2) + (0 if s == last else 1)
            if best is None or sc < score:
                best, score = s, sc
        if best is None:  # cannot happen: the walk stays in the tube
            best = (0, 0)
        i, j = i + best[0], j + best[1]
        if best != (0, 0):
            last = best
        path.append((i, j))
    return np.array(path)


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

    def sweep(self, start, goal, m0: int, M: int, hold: float, t_park: float, grow, extra: int = 0):
        """The reachable cells of each layer from ``start`` at layer m0 until the first layer that holds
        ``goal`` at or after ``t_park`` (then up to ``extra`` layers more, cut after the last that holds
        it; the arrival layer is m0 + len - 1); None when no layer up to M does."""
        tau = self.tau
        layers = []
        R = np.zeros(self.free.shape, bool)
        R[start] = True
        layers.append(R)
        arrive = -1
        m_hold = m0 + int(math.floor(hold / tau + 1e-9))
        last = M if extra <= 0 else None
        for m in range(m0 + 1, M + 1):
            blocked = self.blocked(m)
            if m <= m_hold:  # holding at the start, unless the start is taken
                Rh = R if blocked is None else R & ~blocked
                if Rh.any():
                    layers.append(Rh)
                    R = Rh
                    continue
            R = grow(R) & self.free
            if blocked is not None:
                R &= ~blocked
            if not R.any():
                break
            layers.append(R)
            if arrive < 0:
                if R[goal] and m * tau >= t_park - 1e-9:
                    arrive = m
                    if extra <= 0:
                        break
                    last = min(M, m + extra)
            elif R[goal]:
                arrive = m
            if last is not None and m >= last:
                break
        if arrive < 0:
            return None
        del layers[arrive - m0 + 1:]
        return layers

    def walk_back(self, layers, goal, allow=None) -> np.ndarray:
        """From the goal in the last layer back to the first, each step to the predecessor (3 x 3, staying
        included, the step allowed by ``allow``) with the smallest cost-to-go; ties: stay."""
        F, h = self.F, self.h
        nx, ny = self.free.shape
        path = [goal]
        i, j = goal
        for k in range(len(layers) - 2, -1, -1):
            i0, i1, j0, j1 = max(0, i - 1), min(nx, i + 2), max(0, j - 1), min(ny, j + 2)
            sub = layers[k][i0:i1, j0:j1]
            cost = np.where(sub, F[i0:i1, j0:j1], np.inf)
            if allow is not None:
                for a in range(i0, i1):
                    for b in range(j0, j1):
                        if (a, b) != (i, j) and not allow[i - a, j - b][a, b]:
                            cost[a - i0, b - j0] = np.inf
            if sub[i - i0, j - j0]:
                cost[i - i0, j - j0] -= 1e-3 * h  # ties: stay
            a, b = np.unravel_index(int(np.argmin(cost)), cost.shape)
            i, j = i0 + int(a), j0 + int(b)
            path.append((i, j))
        return np.array(path[::-1])

    def allow(self, retreat: float):
        """Per step s, the cells from which s raises the cost-to-go by at most ``retreat`` (None: all)."""
        if not math.isfinite(retreat):
            return None
        cache = self.__dict__.setdefault("_allow", {})
        A = cache.get(retreat)
        if A is None:
            F = np.where(np.isfinite(self.F), self.F, 1e9)
            nx, ny = F.shape
            A = {}
            for di, dj in _STEPS:
                if di or dj:
                    M = np.zeros((nx, ny), bool)
                    src, dst = _shift(di, dj, nx, ny)
                    M[src] = F[dst] <= F[src] + retreat
                    A[di, dj] = M
            cache[retreat] = A
        return A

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
