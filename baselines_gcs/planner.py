"""``stgcs``: the ST-GCS single-robot planner (Tang et al. 2025) as a :class:`LowLevelPlanner`.

One call: the robot's free space as convex polygons
(:mod:`baselines_gcs.convex`, cached per scenario and footprint), lifted to
space-time ``C x [0, horizon]``; every reservation cut out (exact convex
decomposition, :meth:`~baselines_gcs.gcs.SpaceTimeGraph.subtract`); the
shortest path by relaxation and rounding (:mod:`baselines_gcs.gcs`).

Reservations
    - each constraint of the call (:class:`~stlplan.constraints.MovingFootprint`:
      an earlier robot's plan, a pairwise rule) during its interval
      ``[t_s, t_e]``: its sampled path compressed to its breakpoints (the
      samples where the velocity changes), held at its first sample before
      (robots are present at their starts before their start times) and at
      its last after (until past the horizon), each straight piece swept with
      the two footprints' Minkowski sum grown by the constraint's margin;
    - each moving obstacle of the scenario the same way (its shape's convex
      hull, grown by the robot's footprint and ``epsilon``).
    Discs are the circumscribed ``disc_sides``-gon (the Minkowski sum of two
    such polygons of the same orientation is one again), so a reservation
    contains the true swept region; ``margin`` metres are added to every one.

The robot holds its start until ``start_time`` (the start must be clear of
every reservation until then) and rests at its goal point from its arrival
on (the arrival is after the last reservation that covers the goal; a goal
covered until past the horizon fails). Its trajectory is the space-time path
itself: samples every ``dt`` plus every breakpoint, so linear
interpolation between samples is the planned path exactly, and the
planning space's clearance (:meth:`~stlplan.planners.space.RobotSpace.clear_at`)
at every sample guards against defects before it is returned (the proof is the sets).

Dynamics: a ``single_integrator`` plans with its own ``v_max`` and norm. A
unicycle plans its path with ``v_max`` as a 2-norm limit and then follows
it by turning in place and driving straight, each from rest to rest within
its limits (exact unicycle motion, on the ``dt`` grid): slower than the
planned timing, so against moving reservations the followed plan is only
checked at its samples (the call fails when it collides) and a team's
conflict detection sees the followed plan; the ``...+smooth`` variants are
the way to real unicycle timing.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from stlplan.constraints import ConstraintSet
from stlplan.errors import ParameterError
from stlplan.model import BoxObstacle, CircleObstacle, Robot, Scenario, SingleIntegrator
from stlplan.planners.base import LowLevelPlanner
from stlplan.planners.plans import Deadline, LowLevelPlan
from stlplan.planners.space import RobotSpace
from stlplan.result import Status

from .convex import convex_pieces, footprint_vertices, free_region, known_pieces, minkowski, piece_adjacency
from .gcs import GCSOptions, SpaceTimeGraph, swept_polytope

__all__ = ["STGCSParams", "STGCSPlanner", "reservations", "compress"]


@dataclass(frozen=True)
class STGCSParams:
    """Parameters of the ST-GCS planner.

    Attributes
    ----------
    gcs : GCSOptions
        Relaxation, rounding and solver (:class:`~baselines_gcs.gcs.GCSOptions`).
    decomposition : str
        ``"auto"``: the published convex free space of an imported ST-GCS map
        when the scenario is one, else ``"generic"`` (triangulated and merged).
    margin : float [m]
        Extra clearance kept from static obstacles and added to every reservation.
    disc_sides : int [-]
        Sides of the polygon circumscribed about a disc footprint in reservations.
    obstacle_sides : int [-]
        Sides of the polygon circumscribed about a circle in the static free space.
    min_radius : float [m]
        Space-time pieces whose inscribed ball is smaller are dropped.
    """

    gcs: GCSOptions = field(default_factory=GCSOptions)
    decomposition: str = "auto"
    margin: float = 5e-4
    disc_sides: int = 4
    obstacle_sides: int = 16
    min_radius: float = 1e-3

    def __post_init__(self):
        if self.decomposition not in ("auto", "generic"):
            raise ParameterError(f"decomposition: must be 'auto' or 'generic', got {self.decomposition!r}")
        if not self.margin >= 0:
            raise ParameterError(f"margin: must be >= 0 metres, got {self.margin!r}")
        for k in ("disc_sides", "obstacle_sides"):
            if getattr(self, k) < 4:
                raise ParameterError(f"{k}: must be at least 4, got {getattr(self, k)!r}")
        if not self.min_radius > 0:
            raise ParameterError(f"min_radius: must be > 0 metres, got {self.min_radius!r}")


# --------------------------------------------------------------------------- reservations
def compress(t: np.ndarray, xy: np.ndarray, tol: float = 1e-5) -> tuple[np.ndarray, np.ndarray]:
    """The breakpoints of a path sampled at ``t`` (m,), ``xy`` (m, 2): the fewest samples (first and last
    kept) whose linear interpolation stays within ``tol`` metres (inf-norm) of every sample (greedy: each
    piece as long as it can be). A piecewise-linear path sampled with its breakpoints gives them back."""
    t, xy = np.asarray(t, float), np.asarray(xy, float)
    keep = np.r_[True, np.diff(t) > 1e-12]
    t, xy = t[keep], xy[keep]
    m = len(t)
    if m <= 2:
        return t, xy
    idx = [0]
    i = 0
    while i < m - 1:
        j = i + 1
        step = 1
        # grow the piece i -> j while every sample between stays within tol of the chord
        while True:
            k = min(j + step, m - 1)
            s = (t[i + 1:k] - t[i]) / (t[k] - t[i])
            dev = np.abs(xy[i] + s[:, None] * (xy[k] - xy[i]) - xy[i + 1:k]).max() if k > i + 1 else 0.0
            if dev > tol:
                if step == 1:
                    break
                step = 1
                continue
            j = k
            if j == m - 1:
                break
            step *= 2
        idx.append(j)
        i = j
    return t[idx], xy[idx]


def _pieces(t, xy, t_s: float, t_e: float, t_end: float, tol: float = 1e-5):
    """Straight pieces ``(p0, s0, p1, s1)`` of the path (held before its first and after its last sample)
    within ``[t_s, t_e]`` clipped to ``[0, t_end]``, compressed to within ``tol`` of the samples
    (:func:`compress`), and how far they are from them at most (inf-norm)."""
    lo, hi = max(0.0, t_s), min(t_e, t_end)
    if hi <= lo:
        return [], 0.0
    T0 = np.r_[min(lo, t[0]), t, max(hi, t[-1])]
    X0 = np.vstack([xy[:1], xy, xy[-1:]])
    T, X = compress(T0, X0, tol)
    dev = float(np.max(np.abs(np.c_[np.interp(T0, T, X[:, 0]), np.interp(T0, T, X[:, 1])] - X0))) if len(T0) else 0.0
    out = []
    for k in range(len(T) - 1):
        a, b = max(T[k], lo), min(T[k + 1], hi)
        if b <= a + 1e-12:
            continue
        pa = np.array([np.interp(a, T, X[:, 0]), np.interp(a, T, X[:, 1])])
        pb = np.array([np.interp(b, T, X[:, 0]), np.interp(b, T, X[:, 1])])
        out.append((pa, float(a), pb, float(b)))
    return out, dev


def _shape_vertices(shape, sides: int) -> np.ndarray:
    import shapely

    if isinstance(shape, CircleObstacle):
        from .convex import disc_polygon

        return disc_polygon(shape.radius, sides) + np.asarray(shape.center, float)
    if isinstance(shape, BoxObstacle):
        (x0, y0), (x1, y1) = shape.lo, shape.hi
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)
    h = shapely.geometry.polygon.orient(shapely.Polygon(shape.vertices()).convex_hull, 1.0)
    return np.asarray(h.exterior.coords)[:-1]


def reservations(robot: Robot, scenario: Scenario, constraints: ConstraintSet, *, margin: float, sides: int,
                 t_end: float) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """The space-time polytopes ``(A, b, lo, hi)`` (unit rows, bounding box) the robot must stay out of:
    its constraints' footprints and the moving obstacles, swept along their straight pieces (module notes)."""
    out = []

    def sweep(foot, pieces):
        ext = np.abs(foot).max(axis=0)
        for p0, s0, p1, s1 in pieces:
            A, b = swept_polytope(foot, p0, s0, p1, s1)
            lo = np.r_[np.minimum(p0, p1) - ext, s0]
            hi = np.r_[np.maximum(p0, p1) + ext, s1]
            out.append((A, b, lo, hi))

    for c in constraints.items:
        # a plan sampled along curves (a unicycle's) is compressed to within 5 mm, the footprint grown by
        # the deviation; a piecewise-linear plan sampled at its breakpoints comes back exactly
        pieces, dev = _pieces(np.asarray(c.t, float), np.asarray(c.xy, float), c.t_s, c.t_e, t_end, 5e-3)
        foot = minkowski(footprint_vertices(robot.shape, robot.size + c.margin + margin + dev, sides),
                         footprint_vertices(c.shape, c.size, sides))
        sweep(foot, pieces)
    for ob in scenario.dynamic_obstacles:
        pieces, dev = _pieces(np.asarray(ob.times, float), np.asarray(ob.points, float), 0.0, math.inf, t_end)
        foot = minkowski(_shape_vertices(ob.shape, sides),
                         footprint_vertices(robot.shape, robot.size + scenario.epsilon + margin + dev, sides))
        sweep(foot, pieces)
    return out


def _blocked_until(res, p, t_lo: float, t_hi: float) -> float | None:
    """The latest time in ``[t_lo, t_hi]`` at which the point ``p`` lies inside a reservation
    (None if it never does)."""
    last = None
    p = np.asarray(p, float)
    for A, b, lo, hi in res:
        if np.any(p < lo[:2] - 1e-9) or np.any(p > hi[:2] + 1e-9):
            continue
        rhs = b - A[:, :2] @ p
        a = A[:, 2]
        w_lo, w_hi = t_lo, t_hi
        ok = True
        for ai, ri in zip(a, rhs):
            if ai > 1e-15:
                w_hi = min(w_hi, ri / ai)
            elif ai < -1e-15:
                w_lo = max(w_lo, ri / ai)
            elif ri < 0:
                ok = False
        if ok and w_hi > w_lo + 1e-12:
            last = w_hi if last is None else max(last, w_hi)
    return last


# --------------------------------------------------------------------------- the planner
_CELLS: dict = {}


def _cells(scenario: Scenario, robot: Robot, P: STGCSParams):
    """The robot's convex free-space polygons and their neighbour pairs (cached per scenario object)."""
    key = (id(scenario), robot.shape, robot.size, P.margin, P.obstacle_sides, P.decomposition)
    hit = _CELLS.get(key)
    if hit is not None and hit[0] is scenario:
        return hit[1], hit[2], hit[3]
    cells = known_pieces(scenario, robot) if P.decomposition == "auto" else None
    how = "known" if cells is not None else "generic"
    if cells is None:
        cells = convex_pieces(free_region(scenario, robot.shape, robot.size, margin=P.margin,
                                          sides=P.obstacle_sides))
    pairs = piece_adjacency(cells)
    if len(_CELLS) > 64:
        _CELLS.clear()
    _CELLS[key] = (scenario, cells, pairs, how)
    return cells, pairs, how


def _limits(robot: Robot) -> tuple[float, str]:
    d = robot.dynamics
    if isinstance(d, SingleIntegrator):
        return float(d.v_max), d.norm
    return float(d.v_max), "2"


class STGCSPlanner(LowLevelPlanner):
    """ST-GCS: shortest paths in a space-time graph of convex sets, reservations cut out (module docstring)."""

    Params = STGCSParams
    #: the static clearance of the world (its guard and the team's priority order) is a compiled kernel
    kernels = ("static_clearance",)
    #: summed over a team's calls into ``stats["low_level_totals"]``: the graph's size, the convex
    #: relaxation's and the rounding's seconds, and the low level's whole solve
    team_stats = ("cells", "vertices", "edges", "relaxation_s", "rounding_s", "solve_s")

    def startup_imports(self, scenario=None) -> tuple[str, ...]:
        mods = ("scipy.sparse", "scipy.spatial", "clarabel", "highspy", "stlplan.importers")
        if self.params.gcs.solver != "clarabel":
            mods += ("cvxpy",)
        return mods

    def _plan(self, robot: Robot, scenario: Scenario, constraints: ConstraintSet, *, seed: int,
              deadline: Deadline, warm: LowLevelPlan | None) -> LowLevelPlan:
        P: STGCSParams = self.params
        H = float(scenario.horizon)
        stats: dict = {}
        v_max, norm = _limits(robot)
        cells, pairs, how = _cells(scenario, robot, P)
        stats["decomposition"] = how
        stats["cells"] = len(cells)
        if not cells:
            return LowLevelPlan(Status.FAILED, stats=stats, message="no free space for the robot's footprint")
        start = np.asarray(robot.start_xy, float)
        goal = np.asarray(robot.goal_xy, float)
        t0 = float(robot.start_time)
        res = reservations(robot, scenario, constraints, margin=P.margin, sides=P.disc_sides, t_end=H + 1.0)
        stats["reservations"] = len(res)
        hit = _blocked_until(res, start, 0.0, t0) if t0 > 0 else None
        if hit is not None:
            return LowLevelPlan(Status.FAILED, stats=stats,
                                message=f"its start is run over before its start_time (until {hit:.2f} s)")
        t_park = _blocked_until(res, goal, t0, H + 1.0)
        t_park = t0 if t_park is None else max(t0, t_park)
        if t_park > H:
            return LowLevelPlan(Status.FAILED, stats=stats, message="its goal is occupied until past the horizon")
        g = SpaceTimeGraph.lift(cells, H, v_max, norm, t0)
        for A, b, lo, hi in res:
            if deadline.expired():
                return LowLevelPlan(Status.TIMEOUT, stats=stats, message="time limit while cutting reservations")
            g.subtract(A, b, lo, hi, min_radius=P.min_radius)
        g.connect(pairs)
        stats.update(g.stats)
        if deadline.expired():
            return LowLevelPlan(Status.TIMEOUT, stats=stats, message="time limit while building the graph")
        opts = P.gcs
        if opts.rounding_seed != seed:
            opts = dataclasses.replace(opts, rounding_seed=int(seed))
        sol = g.solve_shortest_path((start[0], start[1], t0), goal, t_park, opts, deadline=deadline)
        stats.update(sol.stats)
        if not sol:
            status = {"timeout": Status.TIMEOUT, "error": Status.ERROR}.get(sol.status, Status.FAILED)
            if deadline.expired():
                status = Status.TIMEOUT
            return LowLevelPlan(status, stats=stats, message=f"ST-GCS: {sol.message or sol.status}")
        t, xy = _timed_path(sol.points, start, t0, v_max, norm)
        if t[-1] > H + 1e-6:
            return LowLevelPlan(Status.FAILED, stats=stats, message="arrives after the horizon")
        heading0 = float(robot.start[2]) if len(robot.start) > 2 else 0.0
        if isinstance(robot.dynamics, SingleIntegrator):
            ts, states = _samples(t, xy, scenario.dt, heading0)
        else:  # a unicycle follows the path: turn in place, drive straight, stop (slower than planned)
            ts, states = _unicycle_follow(xy, robot, scenario.dt, heading0)
            stats["unicycle_retimed"] = 1
            if ts[-1] > H + 1e-9:
                return LowLevelPlan(Status.FAILED, stats=stats, message="its unicycle retiming ends after the horizon")
        # a guard against defects, not the proof (the sets are): every sample clear of everything
        space = RobotSpace(robot, scenario, constraints)
        X = states[:, :2]
        c = space.clear_at(X, ts, ts, ts)
        if np.min(c) < -1e-7 or not np.all(space.in_bounds(X)):
            k = int(np.argmin(c))
            return LowLevelPlan(Status.ERROR, stats=stats,
                                message=f"ST-GCS plan not clear at t = {ts[k]:.2f} s (clearance {c[k]:.3g} m)")
        stats["arrival"] = float(ts[-1])
        return LowLevelPlan(Status.SOLVED, ts, states, stats=stats)


def _timed_path(points: np.ndarray, start, t0: float, v_max: float, norm: str):
    """The path's breakpoints (times, positions) from t = 0, tiny pieces merged and retimed so that no
    piece exceeds the speed limit (the solver's tolerances)."""
    pts = np.asarray(points, float)
    T, X = [0.0], [np.asarray(start, float)]
    if t0 > 0:
        T.append(t0)
        X.append(np.asarray(start, float))
    for x, y, tt in pts[1:]:
        p = np.array([x, y])
        d = np.abs(p - X[-1]).max() if norm == "inf" else float(np.hypot(*(p - X[-1])))
        if d < 1e-9:
            continue  # a wait: kept as a later departure
        need = d / v_max
        tt = max(float(tt), T[-1])
        if tt - T[-1] < need:
            tt = T[-1] + need * (1.0 + 1e-12)
        T.append(tt)  # the straight space-time segment the solver placed in a convex set
        X.append(p)
    return np.array(T), np.array(X)


def _profile(L: float, v_max: float, a_max: float, dt: float) -> np.ndarray:
    """Speeds (N + 1,) at the steps of a motion over distance ``L`` from rest to rest: a symmetric trapezoid
    ``v_k = c min(k, N - k, K)`` (speed linear within each step, so the trapezoid rule integrates it exactly),
    with the fewest steps N that keep ``|dv| <= a_max dt`` and ``v <= v_max``."""
    if L <= 1e-12:
        return np.zeros(1)
    N = 2
    while True:
        K = np.arange(1, N // 2 + 1)
        k = np.arange(1, N)
        S = np.minimum(np.minimum(k[None, :], N - k[None, :]), K[:, None]).sum(axis=1).astype(float)
        c = L / (dt * S)
        ok = (c <= a_max * dt * (1 + 1e-12)) & (c * K <= v_max * (1 + 1e-12))
        if np.any(ok):
            j = int(np.flatnonzero(ok)[0])
            kk = np.arange(N + 1)
            return c[j] * np.minimum(np.minimum(kk, N - kk), K[j])
        N += 1


def _unicycle_follow(xy: np.ndarray, robot: Robot, dt: float, heading0: float):
    """A unicycle trajectory along the path's breakpoints ``xy`` (k, 2): at rest until the first step at or
    after ``start_time``, then per straight piece a turn in place and a straight drive, each from rest to
    rest (:func:`_profile`). Returns sample times (n,) and states (n, 5)."""
    u = robot.dynamics
    k0 = int(math.ceil(robot.start_time / dt - 1e-9))
    rows = [(0.0, xy[0, 0], xy[0, 1], heading0, 0.0, 0.0)]
    if k0 > 0:
        rows.append((k0 * dt, xy[0, 0], xy[0, 1], heading0, 0.0, 0.0))
    t, p, th = k0 * dt, np.asarray(xy[0], float), heading0
    pts = [xy[0]]
    for q in xy[1:]:  # drop waits and merge collinear pieces
        if np.hypot(*(q - pts[-1])) < 1e-9:
            continue
        if len(pts) >= 2:
            a, b = pts[-1] - pts[-2], q - pts[-1]
            if abs(a[0] * b[1] - a[1] * b[0]) < 1e-9 * np.hypot(*a) * np.hypot(*b) and a @ b > 0:
                pts[-1] = q
                continue
        pts.append(q)
    for q in pts[1:]:
        d = q - p
        want = math.atan2(d[1], d[0])
        turn = math.remainder(want - th, 2.0 * math.pi)
        w = _profile(abs(turn), u.omega_max, u.alpha_max, dt) * (1.0 if turn >= 0 else -1.0)
        ang = th + np.r_[0.0, np.cumsum(0.5 * dt * (w[:-1] + w[1:]))]
        for k in range(1, len(w)):
            rows.append((t + k * dt, p[0], p[1], ang[k], 0.0, w[k]))
        t += (len(w) - 1) * dt
        th = want
        L = float(np.hypot(*d))
        v = _profile(L, u.v_max, u.a_max, dt)
        s = np.r_[0.0, np.cumsum(0.5 * dt * (v[:-1] + v[1:]))]
        e = d / L
        for k in range(1, len(v)):
            rows.append((t + k * dt, p[0] + s[k] * e[0], p[1] + s[k] * e[1], th, v[k], 0.0))
        t += (len(v) - 1) * dt
        p = np.asarray(q, float)
    R = np.array(rows)
    return R[:, 0], R[:, 1:]


def _samples(t: np.ndarray, xy: np.ndarray, dt: float, heading0: float) -> tuple[np.ndarray, np.ndarray]:
    """Sample times (n,) at every ``dt`` and every breakpoint and the planning states there (n, 5):
    (x, y, heading of motion, speed, 0)."""
    n = int(math.ceil(t[-1] / dt - 1e-9))
    grid = np.arange(n + 1) * dt
    grid = grid[grid < t[-1] - 1e-9]
    ts = np.unique(np.r_[grid, t])
    ts = ts[np.r_[True, np.diff(ts) > 1e-9]]
    ts[-1] = t[-1]
    x = np.interp(ts, t, xy[:, 0])
    y = np.interp(ts, t, xy[:, 1])
    S = np.zeros((len(ts), 5))
    S[:, 0], S[:, 1] = x, y
    # the heading of the motion into each sample (the start's heading until it first moves), its speed
    h = heading0
    S[0, 2] = heading0
    for k in range(1, len(ts)):
        dx, dy = x[k] - x[k - 1], y[k] - y[k - 1]
        if math.hypot(dx, dy) > 1e-12:
            h = math.atan2(dy, dx)
            S[k, 3] = math.hypot(dx, dy) / (ts[k] - ts[k - 1])
        S[k, 2] = h
    S[-1, 3] = 0.0
    return ts, S
