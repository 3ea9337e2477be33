"""The paper's four benchmark environments as seeded scenario generators.

Env. 1 ``empty``, Env. 2 ``cross-hall``, Env. 3 ``forest`` and Env. 4
``bugtrap`` (paper, section VI, Fig. "Benchmark comparison"). The paper does
not publish its maps; these are built to the description there ("open
workspace", "bottleneck corridors that require cooperative conflict
resolution", "cluttered forest with dense obstacles and narrow passages",
"canonical bugtrap combining wide-open and congested regions"). Sizes,
densities and the reasons for them are in ``docs/ENVIRONMENTS.md``.

Every map is a 30 m x 30 m workspace; robots are the paper's boxes of
half-width 0.2 m with its unicycle limits, ``dt = 0.1``, ``goal_radius =
0.3``, ``epsilon = 0.05``. A generator is a pure function of
``(name, n_robots, seed, options)``: it draws from its own
``numpy.random.Generator(PCG64)``, never from a global one. The map depends
on the seed only (not on ``n_robots``), so one seed gives the same trees or
walls for every team size.

Starts and goals are collision free (footprint clearance above ``epsilon +
clear_margin``), pairwise separated (``||p_i - p_j||_inf >= 2 size + 2
epsilon + sep_margin``, starts among starts and goals among goals),
reachable (same component of a free-space grid, and a finite lower bound of
:func:`stlplan.geometry.shortest_path_length`), and at least ``min_trip``
apart in a straight line. The horizon is ``3 * lower_bound / v_max + 20`` s
for the longest trip, rounded up to a multiple of 10 s.

Examples
--------
>>> from stlplan.envs import make_env, make_query
>>> sc = make_env("forest", 12, seed=3)
>>> sc.n_robots, sc.bounds
(12, (0.0, 0.0, 30.0, 30.0))
>>> import numpy as np
>>> q = make_query("empty", 0, distance=20.0)
>>> round(float(np.linalg.norm(q.robots[0].goal_xy - q.robots[0].start_xy)), 9)
20.0
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace
from typing import Callable

import numpy as np

from .errors import ParameterError, ScenarioError
from .families import FAMILY_NAMES, FamilyOptions, make_family
from .geometry import free_cells
from .scenario import (
    BoxObstacle,
    CircleObstacle,
    Robot,
    Scenario,
    Unicycle,
    check_semantics,
)

__all__ = ["ENV_NAMES", "FAMILY_NAMES", "ALL_ENV_NAMES", "EnvOptions", "options_class", "make_env", "make_query",
           "free_grid", "same_component"]

#: The four benchmark environments of the paper, in its order (Env. 1-4).
ENV_NAMES: tuple[str, ...] = ("empty", "cross-hall", "forest", "bugtrap")
#: Every name :func:`make_env` accepts: the paper's four, then the tight-coordination families
#: (:mod:`stlplan.families`: alcove, corridor-swap, dense, crossing; env_index 5-8).
ALL_ENV_NAMES: tuple[str, ...] = ENV_NAMES + FAMILY_NAMES


def options_class(name: str) -> type:
    """The options dataclass of environment ``name``: :class:`EnvOptions` for the paper's four maps,
    :class:`~stlplan.families.FamilyOptions` for the families."""
    if name in FAMILY_NAMES:
        return FamilyOptions
    if name in ENV_NAMES:
        return EnvOptions
    raise ParameterError(f"name: unknown environment {name!r} (choose from {', '.join(ALL_ENV_NAMES)})")

WORKSPACE = (0.0, 0.0, 30.0, 30.0)


@dataclass(frozen=True)
class EnvOptions:
    """Options of :func:`make_env` (every field can be passed by name).

    Common
    ------
    size : half-width of each robot's box footprint (m), the paper's s_i.
    epsilon : robustness margin of the scenario (m).
    dt, goal_radius : scenario settings.
    clear_margin : extra footprint clearance of starts and goals to
        obstacles and bounds, on top of ``epsilon`` (m).
    sep_margin : extra inf-norm separation of starts (and of goals) on top
        of ``2 size + 2 epsilon`` (m); 0.5 gives 1.0 m between centres.
    min_trip : wanted straight-line start-goal distance (m); relaxed by
        factors of 0.8 only where a map leaves no room for it.
    distance : when set, every start-goal pair is exactly this far apart
        in a straight line (m) (used by :func:`make_query`).
    heading : start heading: ``"random"`` (uniform), ``"goal"`` (towards
        the goal) or ``"zero"``.
    grid_h : cell size of the free-space grid of the reachability check (m).

    cross-hall
    ----------
    corridor : width of the two crossing corridors (m).

    forest
    ------
    density : trees per m^2 (the number is Poisson with mean density x area).
    r_min, r_max : tree radii, uniform (m).
    gap : least free gap between two trees and between a tree and the
        bounds (m); ``None`` means ``2 sqrt(2) (size + epsilon) + 0.1``, the
        diagonal width of the box footprint with its margin, so that every
        gap lets a robot through and the free space is connected.

    bugtrap
    -------
    inside_frac : share of the robots that start inside the trap (at least one).
    opening : width of the trap's mouth (m).
    """

    size: float = 0.2
    epsilon: float = 0.05
    dt: float = 0.1
    goal_radius: float = 0.3
    clear_margin: float = 0.15
    sep_margin: float = 0.5
    min_trip: float = 8.0
    distance: float | None = None
    heading: str = "random"
    grid_h: float = 0.1
    corridor: float = 4.0
    density: float = 0.08
    r_min: float = 0.3
    r_max: float = 0.6
    gap: float | None = None
    inside_frac: float = 0.25
    opening: float = 6.0

    def __post_init__(self):
        for f in ("size", "dt", "goal_radius", "grid_h", "corridor", "r_min", "r_max", "opening"):
            if not getattr(self, f) > 0:
                raise ParameterError(f"{f}: must be > 0, got {getattr(self, f)!r}")
        for f in ("epsilon", "clear_margin", "sep_margin", "min_trip", "density"):
            if not getattr(self, f) >= 0:
                raise ParameterError(f"{f}: must be >= 0, got {getattr(self, f)!r}")
        if self.r_min > self.r_max:
            raise ParameterError(f"r_min: must be <= r_max = {self.r_max!r}, got {self.r_min!r}")
        if self.gap is not None and not self.gap > 0:
            raise ParameterError(f"gap: must be > 0 or None, got {self.gap!r}")
        if self.distance is not None and not self.distance > 0:
            raise ParameterError(f"distance: must be > 0 or None, got {self.distance!r}")
        if self.heading not in ("random", "goal", "zero"):
            raise ParameterError(f"heading: must be 'random', 'goal' or 'zero', got {self.heading!r}")
        if not 0.0 <= self.inside_frac <= 1.0:
            raise ParameterError(f"inside_frac: must be in [0, 1], got {self.inside_frac!r}")


# --------------------------------------------------------------------------- regions
Rect = tuple[float, float, float, float]


@dataclass(frozen=True)
class _Region:
    """A union of rectangles minus a union of rectangles, for sampling points."""

    rects: tuple[Rect, ...]
    holes: tuple[Rect, ...] = ()

    def sample(self, rng: np.random.Generator, k: int) -> np.ndarray:
        R = np.asarray(self.rects, float)
        area = (R[:, 2] - R[:, 0]) * (R[:, 3] - R[:, 1])
        which = rng.choice(len(R), size=k, p=area / area.sum())
        u = rng.random((k, 2))
        P = R[which, :2] + u * (R[which, 2:] - R[which, :2])
        return P[self.contains(P)]

    def contains(self, P: np.ndarray) -> np.ndarray:
        P = np.asarray(P, float).reshape(-1, 2)
        inside = np.zeros(len(P), bool)
        for x0, y0, x1, y1 in self.rects:
            inside |= (P[:, 0] >= x0) & (P[:, 0] <= x1) & (P[:, 1] >= y0) & (P[:, 1] <= y1)
        for x0, y0, x1, y1 in self.holes:
            inside &= ~((P[:, 0] >= x0) & (P[:, 0] <= x1) & (P[:, 1] >= y0) & (P[:, 1] <= y1))
        return inside


@dataclass(frozen=True)
class _Layout:
    """A map and, per robot, where its start and its goal are drawn from."""

    obstacles: tuple
    start_region: Callable[[int], _Region]
    goal_region: Callable[[int], _Region]
    info: dict


def _box(x0, y0, x1, y1) -> BoxObstacle:
    return BoxObstacle((0.5 * (x0 + x1), 0.5 * (y0 + y1)), (x1 - x0, y1 - y0))


# --------------------------------------------------------------------------- the four maps
def _layout_empty(rng, n, o: EnvOptions) -> _Layout:
    everywhere = _Region((WORKSPACE,))
    return _Layout((), lambda i: everywhere, lambda i: everywhere, {})


def _layout_cross_hall(rng, n, o: EnvOptions) -> _Layout:
    """Four solid blocks in the corners leave a plus-shaped hall of two crossing corridors.

    Robots start in the four arms in turn (west, east, south, north) and go
    to the opposite arm, so the west-east and south-north flows cross in
    the central square, which every robot must pass.
    """
    x0, y0, x1, y1 = WORKSPACE
    c = 0.5 * (x0 + x1)
    lo, hi = c - 0.5 * o.corridor, c + 0.5 * o.corridor
    obstacles = (_box(x0, y0, lo, lo), _box(hi, y0, x1, lo), _box(x0, hi, lo, y1), _box(hi, hi, x1, y1))
    arms = {
        "west": _Region(((x0, lo, lo, hi),)),
        "east": _Region(((hi, lo, x1, hi),)),
        "south": _Region(((lo, y0, hi, lo),)),
        "north": _Region(((lo, hi, hi, y1),)),
    }
    order = ("west", "east", "south", "north")
    opposite = {"west": "east", "east": "west", "south": "north", "north": "south"}
    return _Layout(obstacles, lambda i: arms[order[i % 4]], lambda i: arms[opposite[order[i % 4]]],
                   {"corridor": o.corridor, "blocks": [list(map(float, (lo, hi)))]})


def _forest_gap(o: EnvOptions) -> float:
    return o.gap if o.gap is not None else 2.0 * math.sqrt(2.0) * (o.size + o.epsilon) + 0.1


def _layout_forest(rng, n, o: EnvOptions) -> _Layout:
    """A hard-core Poisson forest of round trees.

    The number of trees is Poisson(density x area); each tree is drawn
    uniformly and kept only when its free gap to every kept tree and to the
    bounds is at least ``gap`` (dart throwing). Since a box footprint of
    half-width s + epsilon lies inside a disc of radius sqrt(2)(s + epsilon),
    ``gap > 2 sqrt(2)(s + epsilon)`` makes the grown trees disjoint discs
    strictly inside the bounds: the free space is connected, every passage
    narrow but passable.
    """
    x0, y0, x1, y1 = WORKSPACE
    gap = _forest_gap(o)
    area = (x1 - x0) * (y1 - y0)
    want = int(rng.poisson(o.density * area))
    C = np.empty((0, 2))
    R = np.empty(0)
    tries = 0
    max_tries = 200 * max(want, 1)
    while len(R) < want and tries < max_tries:
        k = 256
        rs = o.r_min + (o.r_max - o.r_min) * rng.random(k)
        cs = rng.random((k, 2))
        lo = np.array([x0, y0]) + (rs + gap)[:, None]
        hi = np.array([x1, y1]) - (rs + gap)[:, None]
        cs = lo + cs * (hi - lo)
        for c, r in zip(cs, rs):
            tries += 1
            if len(R) == 0 or np.min(np.hypot(*(C - c).T) - R - r) >= gap:
                C = np.vstack([C, c])
                R = np.append(R, r)
                if len(R) >= want:
                    break
            if tries >= max_tries:
                break
    obstacles = tuple(CircleObstacle((float(c[0]), float(c[1])), float(r)) for c, r in zip(C, R))
    everywhere = _Region((WORKSPACE,))
    return _Layout(obstacles, lambda i: everywhere, lambda i: everywhere,
                   {"n_trees": len(obstacles), "trees_wanted": want, "gap": gap, "density": o.density})


def _trap_geometry(o: EnvOptions):
    """Walls (x0, y0, x1, y1) of the U-shaped trap and its inner rectangle."""
    t = 1.0  # wall thickness
    X0, Y0, X1, Y1 = 9.0, 7.0, 21.0, 23.0  # outer extent; mouth faces east (+x)
    yc = 0.5 * (Y0 + Y1)
    m0, m1 = yc - 0.5 * o.opening, yc + 0.5 * o.opening
    if not (Y0 + t < m0 and m1 < Y1 - t):
        raise ParameterError(f"opening: must be < {Y1 - Y0 - 2 * t:g} m, got {o.opening:g}")
    walls = (
        (X0, Y0, X0 + t, Y1),  # back wall (west)
        (X0, Y0, X1, Y0 + t),  # floor (south)
        (X0, Y1 - t, X1, Y1),  # roof (north)
        (X1 - t, Y0 + t, X1, m0),  # lower lip
        (X1 - t, m1, X1, Y1 - t),  # upper lip
    )
    inner = (X0 + t, Y0 + t, X1 - t, Y1 - t)
    return walls, inner, (X0, Y0, X1, Y1)


def _layout_bugtrap(rng, n, o: EnvOptions) -> _Layout:
    """A U-shaped trap with a narrow east-facing mouth in the middle of open space.

    The first ``max(1, round(inside_frac n))`` robots start inside the trap
    and have their goals behind it (west of its back wall): the straight
    line is blocked, they must leave through the mouth and go round. The
    others start and end anywhere outside the trap.
    """
    walls, inner, outer = _trap_geometry(o)
    obstacles = tuple(_box(*w) for w in walls)
    n_in = min(n, max(1, int(round(o.inside_frac * n)))) if o.inside_frac > 0 else 0
    x0, y0, x1, y1 = WORKSPACE
    inside = _Region((inner,))
    outside = _Region((WORKSPACE,), holes=(outer,))
    behind = _Region(((x0, y0, outer[0], y1),))
    return _Layout(obstacles, lambda i: inside if i < n_in else outside,
                   lambda i: behind if i < n_in else outside,
                   {"n_inside": n_in, "trap_outer": list(outer), "trap_inner": list(inner),
                    "opening": o.opening})


_LAYOUTS = {"empty": _layout_empty, "cross-hall": _layout_cross_hall, "forest": _layout_forest,
            "bugtrap": _layout_bugtrap}


# --------------------------------------------------------------------------- free-space grid
def free_grid(scenario: Scenario, shape: str = "box", size: float = 0.2, h: float = 0.1,
              threshold: float | None = None):
    """Boolean grid of footprint positions clear of obstacles and bounds (:func:`stlplan.geometry.free_cells`
    on cell centres).

    Cell ``[i, j]`` is centred at ``(x0 + (i + 0.5) h, y0 + (j + 0.5) h)``
    and is free when the footprint there has clearance above ``threshold``
    (default ``scenario.epsilon``).

    Returns
    -------
    free : (nx, ny) bool array
    origin : (2,) array, the lower-left corner ``(x0, y0)``
    """
    thr = scenario.epsilon if threshold is None else threshold
    bx0, by0, bx1, by1 = map(float, scenario.bounds)
    nx = max(1, int(math.ceil((bx1 - bx0) / h - 1e-9)))
    ny = max(1, int(math.ceil((by1 - by0) / h - 1e-9)))
    xs = bx0 + (np.arange(nx) + 0.5) * h
    ys = by0 + (np.arange(ny) + 0.5) * h
    return free_cells(scenario, xs, ys, shape, size, thr), np.array([bx0, by0])


def _labels(free: np.ndarray) -> np.ndarray:
    from scipy import ndimage

    lab, _ = ndimage.label(free)  # 4-connectivity
    return lab


def _cell_label(lab: np.ndarray, origin: np.ndarray, h: float, P: np.ndarray) -> np.ndarray:
    P = np.asarray(P, float).reshape(-1, 2)
    ij = np.floor((P - origin) / h).astype(int)
    ij[:, 0] = np.clip(ij[:, 0], 0, lab.shape[0] - 1)
    ij[:, 1] = np.clip(ij[:, 1], 0, lab.shape[1] - 1)
    return lab[ij[:, 0], ij[:, 1]]


def same_component(scenario: Scenario, a, b, shape: str = "box", size: float = 0.2, h: float = 0.1) -> bool:
    """Whether points ``a`` and ``b`` lie in one free component of :func:`free_grid` (4-connected)."""
    free, origin = free_grid(scenario, shape, size, h)
    lab = _labels(free)
    la, lb = _cell_label(lab, origin, h, np.array([a, b], float))
    return bool(la > 0 and la == lb)


# --------------------------------------------------------------------------- placing robots
class _Placer:
    """Draws starts and goals one robot at a time, with every check vectorized."""

    BATCH = 128
    TRIES = 60  # batches per point before giving up on a start

    def __init__(self, scenario: Scenario, rng: np.random.Generator, o: EnvOptions):
        from .geometry import World

        self.sc = scenario
        self.rng = rng
        self.o = o
        self.world = World(scenario)
        self.need_clear = o.epsilon + o.clear_margin
        self.sep = 2.0 * o.size + 2.0 * o.epsilon + o.sep_margin
        free, self.origin = free_grid(scenario, "box", o.size, o.grid_h)
        self.lab = _labels(free)

    def _valid(self, P: np.ndarray, taken: np.ndarray) -> np.ndarray:
        if len(P) == 0:
            return np.zeros(0, bool)
        ok = self.world.clearance(P, "box", self.o.size) > self.need_clear
        if len(taken):
            d = np.max(np.abs(P[:, None, :] - taken[None, :, :]), axis=2).min(axis=1)
            ok &= d >= self.sep - 1e-12
        ok &= _cell_label(self.lab, self.origin, self.o.grid_h, P) > 0
        return ok

    def _goal_candidates(self, s: np.ndarray, region: _Region, trip: float) -> np.ndarray:
        if self.o.distance is not None:
            ang = self.rng.uniform(-math.pi, math.pi, self.BATCH)
            G = s[None, :] + self.o.distance * np.stack([np.cos(ang), np.sin(ang)], axis=1)
            return G[region.contains(G)]
        G = region.sample(self.rng, self.BATCH)
        return G[np.hypot(*(G - s[None, :]).T) >= trip]

    def place(self, n: int, layout: _Layout) -> tuple[np.ndarray, np.ndarray]:
        starts = np.empty((0, 2))
        goals = np.empty((0, 2))
        for i in range(n):
            s_reg, g_reg = layout.start_region(i), layout.goal_region(i)
            trip = self.o.min_trip
            placed = False
            for attempt in range(self.TRIES):
                S = s_reg.sample(self.rng, self.BATCH)
                S = S[self._valid(S, starts)]
                if len(S) == 0:
                    continue
                s = S[0]
                ls = _cell_label(self.lab, self.origin, self.o.grid_h, s[None])[0]
                for _ in range(4):
                    G = self._goal_candidates(s, g_reg, trip)
                    G = G[self._valid(G, goals)]
                    if len(G):
                        G = G[_cell_label(self.lab, self.origin, self.o.grid_h, G) == ls]
                    if len(G):
                        starts = np.vstack([starts, s])
                        goals = np.vstack([goals, G[0]])
                        placed = True
                        break
                if placed:
                    break
                if attempt % 10 == 9 and self.o.distance is None:
                    trip *= 0.8  # the map leaves no room for the wanted trip here
            if not placed:
                raise ScenarioError(f"robots[{i}]: cannot place a start and a goal "
                                    f"(too many robots for this map: n_robots = {n})")
        return starts, goals


# --------------------------------------------------------------------------- generators
def _options(opts: dict) -> EnvOptions:
    names = {f.name for f in fields(EnvOptions)}
    for k in opts:
        if k not in names:
            raise ParameterError(f"unknown option {k!r} (options: {', '.join(sorted(names))})")
    return EnvOptions(**opts)


def _ceil10(x: float) -> float:
    return float(10.0 * math.ceil(x / 10.0 - 1e-9))


def make_env(name: str, n_robots: int, seed: int, **opts) -> Scenario:
    """One benchmark instance of environment ``name`` with ``n_robots`` robots.

    Parameters
    ----------
    name : one of :data:`ALL_ENV_NAMES` (a family's instance comes from
        :func:`stlplan.families.make_family`, its options are :class:`~stlplan.families.FamilyOptions`)
    n_robots : number of robots (>= 1)
    seed : int, the instance's seed; the map depends on it alone
    **opts : fields of :class:`EnvOptions`

    Returns
    -------
    Scenario
        Robots ``r0 .. r{n-1}``; ``meta`` holds ``env``, ``seed``, the
        options used, map facts and ``lower_bounds`` (per robot, the
        :func:`~stlplan.geometry.shortest_path_length` of its trip, m).

    Raises
    ------
    ParameterError
        Unknown environment, bad ``n_robots``/``seed``, an option that
        :class:`EnvOptions` does not have or a bad option value (the message
        names it).
    ScenarioError
        The robots cannot be placed (far more than the map holds).
    """
    if name not in _LAYOUTS and name not in FAMILY_NAMES:
        raise ParameterError(f"name: unknown environment {name!r} (choose from {', '.join(ALL_ENV_NAMES)})")
    if isinstance(n_robots, bool) or not isinstance(n_robots, (int, np.integer)) or n_robots < 1:
        raise ParameterError(f"n_robots: must be an integer >= 1, got {n_robots!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed: must be an integer >= 0, got {seed!r}")
    n = int(n_robots)
    if name in FAMILY_NAMES:
        return make_family(name, n, int(seed), ALL_ENV_NAMES.index(name) + 1, **opts)
    o = _options(opts)
    map_ss, robot_ss = np.random.SeedSequence([int(seed), ENV_NAMES.index(name)]).spawn(2)
    map_rng = np.random.Generator(np.random.PCG64(map_ss))
    rob_rng = np.random.Generator(np.random.PCG64(robot_ss))
    layout = _LAYOUTS[name](map_rng, n, o)

    dyn = Unicycle()
    base = Scenario(name=f"{name}-n{n}-s{int(seed)}", bounds=WORKSPACE,
                    robots=(Robot("r0", (1.0, 1.0, 0.0), (2.0, 2.0), "box", o.size, 0.0, dyn),),
                    obstacles=layout.obstacles, dt=o.dt, horizon=1e9, goal_radius=o.goal_radius,
                    epsilon=o.epsilon)
    starts, goals = _Placer(base, rob_rng, o).place(n, layout)
    if o.heading == "random":
        thetas = rob_rng.uniform(-math.pi, math.pi, n)
    elif o.heading == "goal":
        thetas = np.arctan2(goals[:, 1] - starts[:, 1], goals[:, 0] - starts[:, 0])
    else:
        thetas = np.zeros(n)
    robots = tuple(Robot(f"r{i}", (float(starts[i, 0]), float(starts[i, 1]), float(thetas[i])),
                         (float(goals[i, 0]), float(goals[i, 1])), "box", o.size, 0.0, dyn)
                   for i in range(n))
    sc = replace(base, robots=robots)
    from .geometry import shortest_path_length

    lbs = {}
    for r in robots:
        lb = shortest_path_length(sc, r.start_xy, r.goal_xy, "box", o.size)
        if not math.isfinite(lb):  # pragma: no cover - the grid check already holds
            raise ScenarioError(f"robots: {r.name} has no path")
        lbs[r.name] = float(lb)
    horizon = _ceil10(max(3.0 * lbs[r.name] / r.v_max + 20.0 for r in robots))
    meta = {
        "generator": "stlplan.envs",
        "env": name,
        "env_index": ENV_NAMES.index(name) + 1,
        "seed": int(seed),
        "n_robots": n,
        "options": {k: v for k, v in asdict(o).items()},
        "map": layout.info,
        "lower_bounds": lbs,
        "straight_lines": {r.name: float(np.hypot(*(r.goal_xy - r.start_xy))) for r in robots},
    }
    sc = replace(sc, horizon=horizon, meta=meta)
    check_semantics(sc)
    return sc


def make_query(name: str, seed: int, **opts) -> Scenario:
    """A one-robot instance of environment ``name`` (the paper's single-robot cBOT benchmark).

    Same as ``make_env(name, 1, seed, **opts)``, named ``{name}-q{seed}``.
    ``distance=20.0`` fixes the straight-line start-goal distance; in
    ``bugtrap`` the robot starts inside the trap.

    >>> make_query("bugtrap", 4).meta["map"]["n_inside"]
    1
    """
    sc = make_env(name, 1, seed, **opts)
    return replace(sc, name=f"{name}-q{int(seed)}", meta={**sc.meta, "query": True})
