"""Tight-coordination scenario families: robots that must yield, back up or wait their turn.

Four seeded generators beside the paper's four maps (:mod:`stlplan.envs`,
which dispatches to them, so ``make_env("alcove", 3, seed=0)`` and
``stlplan scenario make --env alcove`` work):

``alcove``
    A tube (closed at both ends) narrower than two robots with side pockets;
    the robots' order along the tube at their goals is a permutation of their
    order at the starts with at least one inversion, so some robot must pull
    into a pocket while another passes.
``corridor-swap``
    Two groups in two rooms swap ends through a corridor narrower than two
    robots, with widened passing places.
``dense``
    A 10 m x 10 m world with random boxes at a given area density and large
    disc robots (radius 0.3-0.5 m); some robots start facing into a dead end
    (they may reverse: ``v_min < 0``).
``crossing``
    Two single-lane streams (west to east, south to north) cross at a
    junction; robots queue in the arms and must wait for gaps.

Every instance is solvable by construction, by one of two arguments
(``meta["solvable"]`` says which, docs/ENVIRONMENTS.md gives the proofs):

* ``"sequential"`` (corridor-swap, dense, crossing): robots moving one at a
  time in index order while every other robot rests at its start (later
  ones) or its goal (earlier ones) is a collision-free plan: for each robot
  the generator checks that its start and goal are connected on a
  ``grid_h`` occupancy grid of its footprint from which the other robots'
  resting footprints (grown by ``2 epsilon``) are removed
  (:func:`sequential_check`), and the horizon gives every robot in turn
  ``1.5 d / v_max + 10 s``, ``d`` its grid path length.
* ``"pocket"`` (alcove): the tube holds all ``n`` robots on either side of
  its centre pocket, so any reordering is a product of adjacent swaps at
  that pocket (bubble sort: the left robot of a pair pulls in, the right one
  passes, the first pulls out), and the horizon allows 20 s per inversion.

A generator is a pure function of ``(name, n_robots, seed, options)`` with
its own ``numpy.random.Generator(PCG64)`` streams (map, robots), as in
:mod:`stlplan.envs`: the map depends on the seed (and the options) and, in
``alcove``, ``corridor-swap`` and ``crossing``, on the team size, since the
tube, the rooms and the arms are sized for it.

Examples
--------
>>> from stlplan.envs import make_env
>>> sc = make_env("alcove", 3, seed=0)
>>> sc.meta["env"], sc.n_robots, sc.meta["solvable"]["argument"]
('alcove', 3, 'pocket')
>>> make_env("dense", 4, seed=1).robots[0].shape
'disc'
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from .errors import ParameterError, ScenarioError
from .geometry import World, free_cells, pair_clearance, shortest_path_length
from .model import BoxObstacle, Robot, Scenario, Unicycle

__all__ = ["FAMILY_NAMES", "FAMILY_SIZES", "FamilyOptions", "make_family", "sequential_check", "inversions"]

#: The tight-coordination families, in their order (env_index 5-8 in ``meta``).
FAMILY_NAMES: tuple[str, ...] = ("alcove", "corridor-swap", "dense", "crossing")
#: The documented team sizes of each family (the benchmark's cells).
FAMILY_SIZES: dict[str, tuple[int, ...]] = {"alcove": (2, 3, 4), "corridor-swap": (4, 8), "dense": (4, 8, 16),
                                            "crossing": (4, 8, 12)}


@dataclass(frozen=True)
class FamilyOptions:
    """Options of the families (every field can be passed by name, ``--option key=value``).

    Common
    ------
    size : half-width of the box robots (alcove, corridor-swap, crossing) (m).
    epsilon : robustness margin of the scenario (m).
    dt, goal_radius : scenario settings (s, m).
    clear_margin : extra clearance of start and goal footprints to obstacles, on top of ``epsilon`` (m).
    heading : start heading: ``"goal"`` (along the corridor towards the goal; in ``dense`` the
        straight line), ``"random"`` or ``"zero"``; dead-end robots always face into their dead end.
    grid_h : cell size of the grids of the solvability check (m).
    width : free width of every corridor, tube and lane (m); must be below two robots abreast,
        ``2 (2 size + 2 epsilon)``, and above one, ``2 size + 2 epsilon``.
    spacing : distance between neighbouring start (and goal) slots along a corridor (m).

    alcove
    ------
    pockets : number of side pockets (>= 1): one at the tube's centre, the others at seeded slots.
    pocket_width, pocket_depth : size of a pocket along and across the tube (m).
    order : goal order along the tube: ``"random"`` (a seeded permutation with at least one
        inversion) or ``"reverse"`` (every pair swaps).

    corridor-swap
    -------------
    length : corridor length between the two rooms (m).
    passing : number of passing places, evenly spaced.
    passing_length, passing_width : a passing place's length and its free width (m).
    room_spacing : slot spacing inside the rooms (m).

    dense
    -----
    world : side of the square world (m).
    density : share of the world's area covered by boxes.
    box_min, box_max : box sides, uniform (m).
    r_min, r_max : robot radii, uniform (m).
    gap : least free gap between two boxes, a box and a dead end, a box and the bounds (a box closer
        to a bound than this touches it) (m); ``None`` means ``2 r_min + 2 epsilon + 0.2`` = 0.9 m
        (every gap passes a robot of radius 0.35 m; larger ones need the wider passages).
    dead_ends : number of U-shaped dead ends; robot k < dead_ends starts in dead end k, facing in.
    v_min : reverse speed limit of the dead-end robots (m/s, <= 0); the others have 0.
    min_trip : least straight-line start-goal distance (m).
    sep_margin : extra clearance between start footprints (and between goal footprints) (m).

    crossing
    --------
    approach : free arm length between the first queued robot and the junction (m).
    """

    size: float = 0.2
    epsilon: float = 0.05
    dt: float = 0.1
    goal_radius: float = 0.3
    clear_margin: float = 0.1
    heading: str = "goal"
    grid_h: float = 0.05
    width: float = 0.8
    spacing: float = 1.0
    pockets: int = 1
    pocket_width: float = 1.0
    pocket_depth: float = 0.8
    order: str = "random"
    length: float = 10.0
    passing: int = 2
    passing_length: float = 1.6
    passing_width: float = 1.8
    room_spacing: float = 1.2
    world: float = 10.0
    density: float = 0.10
    box_min: float = 0.4
    box_max: float = 1.2
    r_min: float = 0.3
    r_max: float = 0.5
    gap: float | None = None
    dead_ends: int = 2
    v_min: float = -0.5
    min_trip: float = 4.0
    sep_margin: float = 0.3
    approach: float = 2.0

    def __post_init__(self):
        for f in ("size", "dt", "goal_radius", "grid_h", "width", "spacing", "pocket_width", "pocket_depth",
                  "length", "passing_length", "passing_width", "room_spacing", "world", "box_min", "box_max",
                  "r_min", "r_max", "approach"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v > 0 or not math.isfinite(v):
                raise ParameterError(f"{f}: must be a finite number > 0, got {v!r}")
        for f in ("epsilon", "clear_margin", "density", "min_trip", "sep_margin"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v >= 0 or not math.isfinite(v):
                raise ParameterError(f"{f}: must be a finite number >= 0, got {v!r}")
        for f in ("pockets", "passing", "dead_ends"):
            v = getattr(self, f)
            if isinstance(v, bool) or not isinstance(v, int) or v < (1 if f == "pockets" else 0):
                raise ParameterError(f"{f}: must be an integer >= {1 if f == 'pockets' else 0}, got {v!r}")
        if self.heading not in ("goal", "random", "zero"):
            raise ParameterError(f"heading: must be 'goal', 'random' or 'zero', got {self.heading!r}")
        if self.order not in ("random", "reverse"):
            raise ParameterError(f"order: must be 'random' or 'reverse', got {self.order!r}")
        one = 2.0 * self.size + 2.0 * self.epsilon
        if not one < self.width < 2.0 * one:
            raise ParameterError(f"width: must be between one robot ({one:g} m) and two robots abreast "
                                 f"({2 * one:g} m), got {self.width!r}")
        if not self.passing_width >= 2.0 * one + 0.2:
            raise ParameterError(f"passing_width: must be >= {2 * one + 0.2:g} m (two robots abreast), "
                                 f"got {self.passing_width!r}")
        if not (self.pocket_depth > one and self.pocket_width > one):
            raise ParameterError(f"pocket_depth: a pocket must hold a robot clear of the tube ({one:g} m), "
                                 f"got {self.pocket_depth!r} x {self.pocket_width!r}")
        if self.box_min > self.box_max:
            raise ParameterError(f"box_min: must be <= box_max = {self.box_max!r}, got {self.box_min!r}")
        if self.r_min > self.r_max:
            raise ParameterError(f"r_min: must be <= r_max = {self.r_max!r}, got {self.r_min!r}")
        if not -1.0 <= self.v_min <= 0.0:
            raise ParameterError(f"v_min: must be in [-1, 0] (v_max is 1 m/s), got {self.v_min!r}")
        if not self.density < 0.5:
            raise ParameterError(f"density: must be < 0.5, got {self.density!r}")
        if self.gap is not None and not self.gap > 0:
            raise ParameterError(f"gap: must be > 0 or None, got {self.gap!r}")
        if not self.room_spacing > one:
            raise ParameterError(f"room_spacing: must be > {one:g} m (two robots), got {self.room_spacing!r}")
        if not self.spacing > one:
            raise ParameterError(f"spacing: must be > {one:g} m (two robots), got {self.spacing!r}")


def _options(opts: dict) -> FamilyOptions:
    names = {f.name for f in fields(FamilyOptions)}
    for k in opts:
        if k not in names:
            raise ParameterError(f"unknown option {k!r} (options: {', '.join(sorted(names))})")
    return FamilyOptions(**opts)


def _box(x0, y0, x1, y1) -> BoxObstacle:
    return BoxObstacle((0.5 * (x0 + x1), 0.5 * (y0 + y1)), (x1 - x0, y1 - y0))


def _fill(bounds, free_rects) -> tuple[BoxObstacle, ...]:
    """Boxes covering ``bounds`` minus a union of axis-aligned rectangles (x0, y0, x1, y1): the cells of
    the grid made by every rectangle edge that no rectangle covers, merged along x within each row band."""
    X = sorted({bounds[0], bounds[2], *[r[0] for r in free_rects], *[r[2] for r in free_rects]})
    Y = sorted({bounds[1], bounds[3], *[r[1] for r in free_rects], *[r[3] for r in free_rects]})
    out = []
    for y0, y1 in zip(Y[:-1], Y[1:]):
        run = None
        for x0, x1 in zip(X[:-1], X[1:]):
            cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
            covered = any(r[0] <= cx <= r[2] and r[1] <= cy <= r[3] for r in free_rects)
            if not covered:
                run = (run[0], x1) if run is not None else (x0, x1)
            elif run is not None:
                out.append(_box(run[0], y0, run[1], y1))
                run = None
        if run is not None:
            out.append(_box(run[0], y0, run[1], y1))
    return tuple(out)


def inversions(order) -> int:
    """Number of pairs ``i < j`` with ``order[i] > order[j]``."""
    o = list(order)
    return sum(1 for i in range(len(o)) for j in range(i + 1, len(o)) if o[i] > o[j])


# --------------------------------------------------------------------------- layouts
@dataclass
class _Layout:
    bounds: tuple[float, float, float, float]
    obstacles: tuple
    starts: np.ndarray  # (n, 2)
    goals: np.ndarray  # (n, 2)
    headings: np.ndarray | None  # (n,) or None: from the heading option
    shapes: list[str]
    sizes: list[float]
    v_mins: list[float]
    argument: str
    info: dict


def _axis_heading(s, g) -> float:
    return 0.0 if g[0] >= s[0] else math.pi


def _layout_alcove(map_rng, rob_rng, n, o: FamilyOptions) -> _Layout:
    """A tube along x, ``2 n`` slots, a pocket at its centre (and ``pockets - 1`` at seeded slots) on the
    north side; starts on ``n`` seeded slots, goals on ``n`` seeded slots in a permuted order."""
    W, pw, D, sp = o.width, o.pocket_width, o.pocket_depth, o.spacing
    L = 2 * n * sp + pw
    xc = 0.5 * L
    slots = np.array([xc - 0.5 * pw - sp * (k + 0.5) for k in range(n)][::-1]
                     + [xc + 0.5 * pw + sp * (k + 0.5) for k in range(n)])
    pockets = [xc]
    extra = map_rng.permutation(len(slots))[:min(o.pockets - 1, len(slots))]
    pockets += sorted(float(slots[k]) for k in extra)
    bounds = (0.0, 0.0, L, W + D)
    free = [(0.0, 0.0, L, W)] + [(p - 0.5 * pw, W, p + 0.5 * pw, W + D) for p in pockets]
    obstacles = _fill(bounds, free)
    while True:
        s_slots = np.sort(rob_rng.permutation(2 * n)[:n])
        g_slots = np.sort(rob_rng.permutation(2 * n)[:n])
        perm = np.arange(n)[::-1] if o.order == "reverse" else rob_rng.permutation(n)
        # robot i (i-th from the west at the starts) takes the perm[i]-th goal slot from the west
        if n == 1 or inversions(perm) >= 1:
            g_of = g_slots[perm]
            if np.all(g_of != s_slots):
                break
    y = 0.5 * W
    starts = np.stack([slots[s_slots], np.full(n, y)], 1)
    goals = np.stack([slots[g_of], np.full(n, y)], 1)
    info = {"tube": [0.0, 0.0, L, W], "width": W, "pockets": [[p - 0.5 * pw, W, p + 0.5 * pw, W + D]
                                                              for p in pockets],
            "goal_order": [int(v) for v in perm], "inversions": inversions(perm)}
    return _Layout(bounds, obstacles, starts, goals, None, ["box"] * n, [o.size] * n, [0.0] * n, "pocket",
                   info)


def _room_slots(x0, y0, x1, y1, sp) -> np.ndarray:
    nx = max(1, int(math.floor((x1 - x0) / sp + 1e-9)))
    ny = max(1, int(math.floor((y1 - y0) / sp + 1e-9)))
    xs = x0 + (x1 - x0 - (nx - 1) * sp) / 2 + sp * np.arange(nx)
    ys = y0 + (y1 - y0 - (ny - 1) * sp) / 2 + sp * np.arange(ny)
    return np.array([(x, y) for x in xs for y in ys])


def _layout_corridor_swap(map_rng, rob_rng, n, o: FamilyOptions) -> _Layout:
    """Two square rooms joined by a corridor; robots ``0 .. ceil(n/2)-1`` start in the west room and go to
    the east room, the others the other way; passing places widen the corridor to the north."""
    gw = (n + 1) // 2
    ge = n - gw
    sp = o.room_spacing
    k = int(math.ceil(math.sqrt(gw + ge))) + 1  # slots per room side: both groups and room to move
    R = k * sp
    W, Lc = o.width, o.length
    H = max(R, 2.0 * (o.passing_width - 0.5 * W))
    yc = 0.5 * H
    c0, c1 = yc - 0.5 * W, yc + 0.5 * W
    bounds = (0.0, 0.0, 2 * R + Lc, H)
    ry0, ry1 = yc - 0.5 * R, yc + 0.5 * R
    west = (0.0, ry0, R, ry1)
    east = (R + Lc, ry0, 2 * R + Lc, ry1)
    free = [west, east, (R, c0, R + Lc, c1)]
    places = []
    for q in range(o.passing):
        xm = R + Lc * (q + 1) / (o.passing + 1)
        pl = (xm - 0.5 * o.passing_length, c0, xm + 0.5 * o.passing_length, c0 + o.passing_width)
        places.append(list(pl))
        free.append(pl)
    obstacles = _fill(bounds, free)
    mouth_w = np.array([R, yc])
    mouth_e = np.array([R + Lc, yc])
    Sw = _room_slots(*west, sp)
    Se = _room_slots(*east, sp)
    Sw = Sw[np.max(np.abs(Sw - mouth_w), axis=1) >= 1.0]  # the slot at a mouth would close it
    Se = Se[np.max(np.abs(Se - mouth_e), axis=1) >= 1.0]
    # West group: starts nearest the mouth first (robot 0 leaves first), goals farthest first.
    pw_ = map_rng.permutation(len(Sw))
    pe_ = map_rng.permutation(len(Se))
    w_start, w_goal = Sw[pw_[:gw]], Sw[pw_[gw:gw + ge]]
    e_start, e_goal = Se[pe_[:ge]], Se[pe_[ge:ge + gw]]
    w_start = w_start[np.argsort(np.hypot(*(w_start - mouth_w).T))]
    e_goal = e_goal[np.argsort(-np.hypot(*(e_goal - mouth_e).T))]
    e_start = e_start[np.argsort(np.hypot(*(e_start - mouth_e).T))]
    w_goal = w_goal[np.argsort(-np.hypot(*(w_goal - mouth_w).T))]
    starts = np.concatenate([w_start, e_start])
    goals = np.concatenate([e_goal, w_goal])
    info = {"rooms": [list(west), list(east)], "corridor": [R, c0, R + Lc, c1], "width": W,
            "passing_places": places, "groups": [gw, ge]}
    return _Layout(bounds, obstacles, starts, goals, None, ["box"] * n, [o.size] * n, [0.0] * n,
                   "sequential", info)


def _layout_crossing(map_rng, rob_rng, n, o: FamilyOptions) -> _Layout:
    """A plus of two single lanes; robots ``0 .. ceil(n/2)-1`` queue in the west arm (front first) and go
    east, the others queue in the south arm and go north; goals fill the far arms farthest first."""
    kw = (n + 1) // 2
    ks = n - kw
    k = max(kw, ks, 1)
    W, sp = o.width, o.spacing
    A = o.approach + (k + 0.5) * sp  # arm length (the seeded shift below moves a queue back by < sp / 2)
    S = 2 * A + W
    lo, hi = A, A + W
    yc = xc = A + 0.5 * W
    bounds = (0.0, 0.0, S, S)
    obstacles = (_box(0, 0, lo, lo), _box(hi, 0, S, lo), _box(0, hi, lo, S), _box(hi, hi, S, S))
    q = lo - o.approach - sp * (np.arange(k) + 0.5)  # queue slots along an arm, front first (coordinate < lo)
    f = hi + o.approach + sp * (np.arange(k) + 0.5)  # goal slots in the far arm, nearest first
    w_start = np.stack([q[:kw], np.full(kw, yc)], 1)
    w_goal = np.stack([f[:kw][::-1], np.full(kw, yc)], 1)
    s_start = np.stack([np.full(ks, xc), q[:ks]], 1)
    s_goal = np.stack([np.full(ks, xc), f[:ks][::-1]], 1)
    # a seeded shift of each stream along its arm (which stream is closer to the junction)
    sh = map_rng.uniform(0.0, 0.5 * sp, 2)
    w_start[:, 0] -= sh[0]
    s_start[:, 1] -= sh[1]
    starts = np.concatenate([w_start, s_start])
    goals = np.concatenate([w_goal, s_goal])
    headings = np.array([0.0] * kw + [0.5 * math.pi] * ks)
    info = {"junction": [lo, lo, hi, hi], "width": W, "arm": A, "streams": [kw, ks], "shift": sh.tolist()}
    return _Layout(bounds, obstacles, starts, goals, headings, ["box"] * n, [o.size] * n, [0.0] * n,
                   "sequential", info)


def _dense_gap(o: FamilyOptions) -> float:
    return o.gap if o.gap is not None else 2.0 * o.r_min + 2.0 * o.epsilon + 0.2


def _layout_dense(map_rng, rob_rng, n, o: FamilyOptions) -> _Layout:
    """Dead ends first (U-shaped walls, 0.2 m thick, opening in a seeded axis direction), then boxes by
    dart throwing until their area reaches ``density``; then the robots (see :func:`_place_dense`)."""
    Wd = o.world
    bounds = (0.0, 0.0, Wd, Wd)
    gap = _dense_gap(o)
    t = 0.2
    obstacles: list[BoxObstacle] = []
    reserved: list[tuple] = []  # rectangles kept clear of boxes (dead ends with their aprons)
    de_robots = []
    radii_de = o.r_min + (o.r_max - o.r_min) * map_rng.random(o.dead_ends)
    for k in range(o.dead_ends):
        r = float(radii_de[k])
        iw = 2 * r + 2 * o.epsilon + 0.3  # inner width
        idp = 2 * r + 0.8  # inner depth
        ow, od = iw + 2 * t, idp + t
        for _ in range(500):
            d = int(map_rng.integers(4))  # opening: 0 east, 1 north, 2 west, 3 south
            ex, ey = (od, ow) if d in (0, 2) else (ow, od)
            x0 = map_rng.uniform(0.0, Wd - ex)
            y0 = map_rng.uniform(0.0, Wd - ey)
            rect = (x0, y0, x0 + ex, y0 + ey)
            apron = {0: (rect[2], y0, rect[2] + gap, rect[3]), 2: (x0 - gap, y0, x0, rect[3]),
                     1: (x0, rect[3], rect[2], rect[3] + gap), 3: (x0, y0 - gap, rect[2], y0)}[d]
            big = (min(rect[0], apron[0]), min(rect[1], apron[1]), max(rect[2], apron[2]), max(rect[3], apron[3]))
            if big[0] < 0 or big[1] < 0 or big[2] > Wd or big[3] > Wd:
                continue
            if any(_rect_gap(big, q) < gap for q in reserved):
                continue
            break
        else:
            raise ScenarioError(f"dead_ends: cannot place dead end {k} in a {Wd:g} m world")
        x0, y0, x1, y1 = rect
        if d == 0:  # closed to the west
            walls = [(x0, y0, x1, y0 + t), (x0, y1 - t, x1, y1), (x0, y0 + t, x0 + t, y1 - t)]
            start, head = (x0 + t + r + 0.2, 0.5 * (y0 + y1)), math.pi
        elif d == 2:
            walls = [(x0, y0, x1, y0 + t), (x0, y1 - t, x1, y1), (x1 - t, y0 + t, x1, y1 - t)]
            start, head = (x1 - t - r - 0.2, 0.5 * (y0 + y1)), 0.0
        elif d == 1:  # closed to the south
            walls = [(x0, y0, x0 + t, y1), (x1 - t, y0, x1, y1), (x0 + t, y0, x1 - t, y0 + t)]
            start, head = (0.5 * (x0 + x1), y0 + t + r + 0.2), -0.5 * math.pi
        else:
            walls = [(x0, y0, x0 + t, y1), (x1 - t, y0, x1, y1), (x0 + t, y1 - t, x1 - t, y1)]
            start, head = (0.5 * (x0 + x1), y1 - t - r - 0.2), 0.5 * math.pi
        obstacles += [_box(*w) for w in walls]
        reserved.append(big)
        de_robots.append((start, head, r, list(rect), d, apron))
    area = 0.0
    want = o.density * Wd * Wd
    boxes = []
    tries = 0
    while area < want and tries < 5000:
        tries += 1
        w, h = o.box_min + (o.box_max - o.box_min) * map_rng.random(2)
        x0, y0 = map_rng.uniform(0.0, Wd - w), map_rng.uniform(0.0, Wd - h)
        x0 = 0.0 if x0 < gap else (Wd - w if Wd - w - x0 < gap else x0)  # touch a bound or leave a gap
        y0 = 0.0 if y0 < gap else (Wd - h if Wd - h - y0 < gap else y0)
        rect = (x0, y0, x0 + w, y0 + h)
        if any(_rect_gap(rect, q) < gap for q in reserved + boxes):
            continue
        boxes.append(rect)
        area += w * h
    obstacles += [_box(*b) for b in boxes]
    info = {"boxes": len(boxes), "box_area": area, "density": area / (Wd * Wd), "gap": gap,
            "dead_ends": [{"rect": de[3], "opening": "ENWS"[de[4]], "apron": list(de[5])} for de in de_robots]}
    return _Layout(bounds, tuple(obstacles), np.empty((0, 2)), np.empty((0, 2)), None, [], [], [], "sequential",
                   {**info, "_dead_end_robots": de_robots})


def _rect_gap(a, b) -> float:
    """Free gap between two rectangles (0 when they touch or overlap; Chebyshev along the axes)."""
    dx = max(b[0] - a[2], a[0] - b[2], 0.0)
    dy = max(b[1] - a[3], a[1] - b[3], 0.0)
    return math.hypot(dx, dy)


# --------------------------------------------------------------------------- solvability check
class _Grids:
    """Per footprint, the occupancy grid of cell centres (``free_cells``), cached."""

    def __init__(self, sc: Scenario, h: float):
        self.sc, self.h = sc, h
        bx0, by0, bx1, by1 = sc.bounds
        self.nx = max(1, int(math.ceil((bx1 - bx0) / h - 1e-9)))
        self.ny = max(1, int(math.ceil((by1 - by0) / h - 1e-9)))
        self.gx = bx0 + (np.arange(self.nx) + 0.5) * h
        self.gy = by0 + (np.arange(self.ny) + 0.5) * h
        self.origin = np.array([bx0, by0])
        self._free: dict = {}

    def free(self, shape: str, size: float) -> np.ndarray:
        key = (shape, round(size, 9))
        if key not in self._free:
            self._free[key] = free_cells(self.sc, self.gx, self.gy, shape, size, self.sc.epsilon)
        return self._free[key]

    def cell(self, p) -> tuple[int, int]:
        i = int(np.clip(math.floor((p[0] - self.origin[0]) / self.h), 0, self.nx - 1))
        j = int(np.clip(math.floor((p[1] - self.origin[1]) / self.h), 0, self.ny - 1))
        return i, j

    def block(self, free: np.ndarray, p, shape_i, s_i, shape_j, s_j, need: float) -> None:
        """Clear the cells where footprint i would come within ``need`` of footprint j resting at ``p``."""
        reach = s_i + s_j + need + 2 * self.h
        i0, i1 = np.searchsorted(self.gx, [p[0] - reach, p[0] + reach])
        j0, j1 = np.searchsorted(self.gy, [p[1] - reach, p[1] + reach])
        if i1 <= i0 or j1 <= j0:
            return
        X, Y = np.meshgrid(self.gx[i0:i1], self.gy[j0:j1], indexing="ij")
        P = np.stack([X, Y], -1)
        c = pair_clearance(P, np.asarray(p, float)[None, None, :], shape_i, s_i, shape_j, s_j)
        free[i0:i1, j0:j1] &= c > need


def _can_move(g: _Grids, rs, i: int, moved, need: float):
    """Whether robot ``i`` can go from its start to its goal while the robots in ``moved`` rest at their
    goals and the others at their starts: (ok, free grid, start cell, goal cell)."""
    from scipy import ndimage

    ri = rs[i]
    free = g.free(ri.shape, ri.size).copy()
    for j, rj in enumerate(rs):
        if j != i:
            g.block(free, rj.goal_xy if j in moved else rj.start_xy, ri.shape, ri.size, rj.shape, rj.size, need)
    a, b = g.cell(ri.start_xy), g.cell(ri.goal_xy)
    lab, _ = ndimage.label(free)
    return bool(lab[a] != 0 and lab[a] == lab[b]), free, a, b


def sequential_check(sc: Scenario, h: float = 0.05, order=None) -> tuple[list[int], list[float]] | None:
    """An order in which the robots, moving one at a time, make a collision-free plan (geometrically).

    While robot ``i`` moves, the robots moved before it rest at their goals and the others at their
    starts; its start and goal must lie in one 4-connected component of the ``h`` grid of its
    footprint's free positions (clearance > ``epsilon``) from which every cell whose footprint comes
    within ``2 epsilon + h`` of a resting robot is removed. With ``order`` (robot indices) that order
    is checked; else the order is greedy: each time, the lowest-index robot that can move (index order
    when that works).

    Returns
    -------
    (order, lengths) or None
        The order and, per robot (by index), the 16-neighbour grid path length (m) of its move; None
        when the order is blocked (the greedy one got stuck).
    """
    from .costtogo import grid_distances

    g = _Grids(sc, h)
    rs = sc.robots
    need = 2.0 * sc.epsilon + h
    done: list[int] = []
    lengths = [0.0] * len(rs)
    todo = list(order) if order is not None else None
    while len(done) < len(rs):
        cands = [todo[len(done)]] if todo is not None else [i for i in range(len(rs)) if i not in done]
        for i in cands:
            ok, free, a, b = _can_move(g, rs, i, set(done), need)
            if ok:
                lengths[i] = float(grid_distances(free, h, np.array([a]), np.array([0.0]))[b])
                done.append(i)
                break
        else:
            return None
    return done, lengths


# --------------------------------------------------------------------------- dense robots
def _place_dense(base: Scenario, lay: _Layout, rob_rng, n: int, o: FamilyOptions):
    """Dead-end robots first, then the others: uniform candidates clear of obstacles and of the robots
    placed so far (start among starts, goal among goals), at least ``min_trip`` apart, kept when the
    sequential check still holds for every robot placed so far."""
    de = lay.info.pop("_dead_end_robots")
    world = World(base)
    robots: list[Robot] = []
    need = 2.0 * o.epsilon + o.grid_h
    Wd = o.world
    dyn0 = Unicycle()
    aprons = np.array([d[5] for d in de]).reshape(-1, 4)  # nobody rests in front of a dead end

    order: list[int] = []  # the sequential plan's order of the robots placed so far

    def off_aprons(P, r):
        ok = np.ones(len(P), bool)
        for x0, y0, x1, y1 in aprons:
            ok &= ~((P[:, 0] > x0 - r) & (P[:, 0] < x1 + r) & (P[:, 1] > y0 - r) & (P[:, 1] < y1 + r))
        return ok

    for i in range(n):
        if i < len(de):
            s, head, r = de[i][:3]
            s = np.array(s)
            dyn = Unicycle(v_min=o.v_min)
        else:
            r = float(o.r_min + (o.r_max - o.r_min) * rob_rng.random())
            s, head, dyn = None, None, dyn0
        placed = False
        for _ in range(400):
            if s is None:
                S = rob_rng.uniform(r, Wd - r, (64, 2))
            else:
                S = s[None, :]
            ok = world.clearance(S, "disc", r) > o.epsilon + o.clear_margin
            if s is None:
                ok &= off_aprons(S, r)
            for q in robots:
                ok &= pair_clearance(S, q.start_xy[None], "disc", r, "disc", q.size) > 2 * o.epsilon + o.sep_margin
            if not ok.any():
                if s is not None:
                    break
                continue
            si = S[np.flatnonzero(ok)[np.argmin(world.clearance(S[ok], "disc", r))]]  # hugging a wall: blocks least
            G = rob_rng.uniform(r, Wd - r, (64, 2))
            ok = world.clearance(G, "disc", r) > o.epsilon + o.clear_margin
            ok &= np.hypot(*(G - si).T) >= o.min_trip
            ok &= off_aprons(G, r)
            for q in robots:
                ok &= pair_clearance(G, q.goal_xy[None], "disc", r, "disc", q.size) > 2 * o.epsilon + o.sep_margin
            G = G[ok]
            for gi in G[np.argsort(world.clearance(G, "disc", r))][:4]:
                th = head if head is not None else _heading(o, si, gi, rob_rng)
                cand = Robot(f"r{i}", (float(si[0]), float(si[1]), float(th)), (float(gi[0]), float(gi[1])),
                             "disc", r, 0.0, dyn)
                rs = robots + [cand]
                g = _Grids(base.with_robots(rs), o.grid_h)
                # the new robot moves last (the others see it at its start), else first (they see it at its goal)
                for first in (False, True):
                    ahead = {i} if first else set()
                    if _can_move(g, rs, i, set() if first else set(order), need)[0] and \
                            all(_can_move(g, rs, j, set(order[:p]) | ahead, need)[0] for p, j in enumerate(order)):
                        robots.append(cand)
                        order[:] = [i] + order if first else order + [i]
                        placed = True
                        break
                if placed:
                    break
            if placed:
                break
        if not placed:
            raise ScenarioError(f"robots[{i}]: cannot place a start and a goal that keep the instance "
                                f"solvable (too many robots for this world: n_robots = {n})")
    return robots, order


def _heading(o: FamilyOptions, s, g, rng) -> float:
    if o.heading == "random":
        return float(rng.uniform(-math.pi, math.pi))
    if o.heading == "zero":
        return 0.0
    return float(math.atan2(g[1] - s[1], g[0] - s[0]))


# --------------------------------------------------------------------------- generator
_LAYOUTS = {"alcove": _layout_alcove, "corridor-swap": _layout_corridor_swap, "dense": _layout_dense,
            "crossing": _layout_crossing}


def _ceil10(x: float) -> float:
    return float(10.0 * math.ceil(x / 10.0 - 1e-9))


def make_family(name: str, n_robots: int, seed: int, env_index: int, **opts) -> Scenario:
    """One instance of family ``name`` (called by :func:`stlplan.envs.make_env`, which checks the
    name, ``n_robots`` and ``seed``).

    Returns
    -------
    Scenario
        Robots ``r0 .. r{n-1}``; ``meta`` holds ``env``, ``env_index``, ``seed``, the options, map facts,
        ``lower_bounds`` (per robot, :func:`~stlplan.geometry.shortest_path_length`, m),
        ``straight_lines`` and ``solvable`` (the argument and, for ``"sequential"``, each robot's grid
        path length of the sequential plan).

    Raises
    ------
    ParameterError
        An unknown or bad option (the message names it).
    ScenarioError
        The robots cannot be placed so that the instance stays solvable.
    """
    from .scenario import check_semantics

    o = _options(opts)
    n = int(n_robots)
    map_ss, robot_ss = np.random.SeedSequence([int(seed), env_index - 1]).spawn(2)
    map_rng = np.random.Generator(np.random.PCG64(map_ss))
    rob_rng = np.random.Generator(np.random.PCG64(robot_ss))
    lay = _LAYOUTS[name](map_rng, rob_rng, n, o)
    base = Scenario(name=f"{name}-n{n}-s{int(seed)}", bounds=lay.bounds, robots=(), obstacles=lay.obstacles,
                    dt=o.dt, horizon=1e9, goal_radius=o.goal_radius, epsilon=o.epsilon)
    if name == "dense":
        info = dict(lay.info)
        for attempt in range(3):  # a crowded draw can get stuck: two more robot streams of the same seed
            try:
                lay.info = dict(info)
                robots, dense_order = _place_dense(base, lay, rob_rng, n, o)
                break
            except ScenarioError:
                if attempt == 2:
                    raise
                rob_rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(
                    [int(seed), env_index - 1, attempt + 1])))
        lay.info["placement_attempts"] = attempt + 1
        robots = tuple(robots)
    else:
        heads = lay.headings
        if heads is None or o.heading != "goal":
            heads = np.array([_axis_heading(s, g) if o.heading == "goal" else _heading(o, s, g, rob_rng)
                              for s, g in zip(lay.starts, lay.goals)])
        robots = tuple(Robot(f"r{i}", (float(lay.starts[i, 0]), float(lay.starts[i, 1]), float(heads[i])),
                             (float(lay.goals[i, 0]), float(lay.goals[i, 1])), lay.shapes[i], lay.sizes[i], 0.0,
                             Unicycle(v_min=lay.v_mins[i])) for i in range(n))
    sc = replace(base, robots=robots)
    lbs = {}
    for r in robots:
        lb = shortest_path_length(sc, r.start_xy, r.goal_xy, r.shape, r.size)
        if not math.isfinite(lb):
            raise ScenarioError(f"robots: {r.name} has no path")
        lbs[r.name] = float(lb)
    solvable: dict = {"argument": lay.argument}
    if lay.argument == "sequential":
        seq = sequential_check(sc, o.grid_h, order=dense_order if name == "dense" else None)
        if seq is None:
            raise ScenarioError(f"{name}: the sequential plan is blocked (options too tight for "
                                f"n_robots = {n})")
        solvable["order"] = [robots[i].name for i in seq[0]]
        seq = seq[1]
        solvable["path_lengths"] = {r.name: d for r, d in zip(robots, seq)}
        horizon = _ceil10(20.0 + sum(1.5 * d / r.v_max + 10.0 for r, d in zip(robots, seq)))
    else:
        inv = lay.info["inversions"]
        solvable["inversions"] = inv
        horizon = _ceil10(max(3.0 * lbs[r.name] / r.v_max for r in robots) + 20.0 + 20.0 * inv)
    meta = {
        "generator": "stlplan.families",
        "env": name,
        "env_index": env_index,
        "seed": int(seed),
        "n_robots": n,
        "options": dict(asdict(o)),
        "map": lay.info,
        "lower_bounds": lbs,
        "straight_lines": {r.name: float(np.hypot(*(r.goal_xy - r.start_xy))) for r in robots},
        "solvable": solvable,
    }
    sc = replace(sc, horizon=horizon, meta=meta)
    check_semantics(sc)
    return sc
