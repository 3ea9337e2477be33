"""Import the ST-GCS benchmark (Tang et al. 2025, repository reso1/stgcs) as scenarios.

The data lie in ``shared/anchors/stgcs/`` beside the project: three maps
(``environments.json``: ``empty2d``, ``simple2d``, ``complex2d``) and 360
instances (``problems_<env>.json``: 10 team sizes x 12 seeds each).

How a map becomes a ``stlplan.scenario/1`` world
------------------------------------------------
ST-GCS describes a map by its *free configuration space* C: convex polygons
that the robot's centre must stay in (obstacles "already shrunk-out by
robot_radius"). Its robots are discs of radius r = ``robot_radius``. The
scenario needs workspace obstacles instead, so:

- the free *workspace* is C grown by r (shapely buffer; round joins drawn
  as circumscribed polygons, so it contains the exact C + disc(r), and
  exceeds it by at most 0.5 % of r at C's convex corners), plus a slack of
  1e-6 m so that a centre on the border of C is strictly clear;
- the bounds are ST-GCS's bounds grown by r + slack (a centre on the
  border of the bounds box keeps its disc inside);
- the obstacles are bounds minus free workspace, cut into simple polygons
  (the format allows no holes: a polygon with holes is cut by vertical
  lines through its holes until none is left).

So a disc robot of radius r is clear exactly where its centre is in C (up
to the closing of C, slivers narrower than 2r that C leaves out): every
trajectory ST-GCS may return is collision free here, and the planners of
this project get the same room, not more. ST-GCS's ``static_obstacle_polygons``
(used there only for drawing) are not used.

Robots are discs; dynamics ``single_integrator`` with ST-GCS's ``vlimit``
and ``norm "inf"`` (ST-GCS limits each axis: ``|dx| <= vlimit dt``);
``start_time`` is ST-GCS's departure time ``t0``; the horizon is its
``tmax``. ``simple2d``'s moving discs become ``dynamic_obstacles`` moving
from ``x0`` to ``xt`` during ``[t_start, t_end]``. ``meta["stgcs"]``
keeps the instance's ids (map, number of agents, seed, list index) so a
benchmark can look the published result up in ``results.json``
(``results[env][method][str(n)]["costs_per_instance"][index]``; a cost is
arrival time minus ``t0``).

Semantic difference to keep in mind: here a robot is present at its start
before its ``start_time`` (the format says so); ST-GCS does not check a
robot before it departs.

Examples
--------
>>> from stlplan.importers import load_stgcs, stgcs_instances
>>> len(stgcs_instances())
360
>>> sc = load_stgcs("simple2d", 4, 0)  # doctest: +SKIP
"""

from __future__ import annotations

import json
import math
import os
from functools import lru_cache
from pathlib import Path

import numpy as np

from .errors import ScenarioError
from .scenario import (
    CircleObstacle,
    DynamicObstacle,
    PolygonObstacle,
    Robot,
    Scenario,
    SingleIntegrator,
    check_semantics,
)

__all__ = [
    "STGCS_ENVS",
    "stgcs_data_dir",
    "stgcs_instances",
    "load_stgcs",
    "stgcs_world",
    "free_space_to_obstacles",
    "split_holes",
]

#: ST-GCS's three maps, in the order of its paper.
STGCS_ENVS: tuple[str, ...] = ("empty2d", "simple2d", "complex2d")

#: Where the JSON Schema of ``stlplan.scenario/1`` ships inside the package.

_SLACK = 1e-6
_QUAD_SEGS = 16


# --------------------------------------------------------------------------- data files
def stgcs_data_dir(data_dir: str | os.PathLike | None = None) -> Path:
    """Folder of the ST-GCS JSON files.

    ``data_dir`` if given, else ``$STLPLAN_STGCS_DIR``, else
    ``shared/anchors/stgcs`` inside or beside the project checkout.
    """
    if data_dir is not None:
        cands = [Path(data_dir)]
    elif os.environ.get("STLPLAN_STGCS_DIR"):
        cands = [Path(os.environ["STLPLAN_STGCS_DIR"])]
    else:
        root = Path(__file__).resolve().parents[1]
        cands = [root / "shared" / "anchors" / "stgcs", root.parent / "shared" / "anchors" / "stgcs"]
    for c in cands:
        if (c / "environments.json").is_file():
            return c
    raise ScenarioError(f"stgcs: data not found (looked in {', '.join(map(str, cands))})")


@lru_cache(maxsize=8)
def _read_json(path: str) -> dict:
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError) as e:
        raise ScenarioError(f"{path}: cannot read: {e}") from None


def _environments(data_dir) -> dict:
    return _read_json(str(stgcs_data_dir(data_dir) / "environments.json"))["environments"]


def _problems(env: str, data_dir) -> dict:
    return _read_json(str(stgcs_data_dir(data_dir) / f"problems_{env}.json"))["problems"]


def stgcs_instances(data_dir: str | os.PathLike | None = None) -> list[tuple[str, int, int]]:
    """Every ST-GCS benchmark instance as ``(env, n_robots, seed)``, in file order."""
    out = []
    for env in STGCS_ENVS:
        probs = _problems(env, data_dir)
        for n in sorted(probs, key=int):
            for inst in probs[n]:
                out.append((env, int(n), int(inst["seed"])))
    return out


# --------------------------------------------------------------------------- geometry
def split_holes(poly) -> list:
    """Cut a shapely polygon into polygons without holes.

    Each cut is a vertical line through a point inside the first hole, so
    both halves have that hole opened to the outside; repeated until no
    hole is left. The pieces cover ``poly`` exactly and overlap only on
    the cut lines.
    """
    import shapely
    from shapely.geometry import box

    todo = [poly]
    out = []
    while todo:
        p = todo.pop()
        if p.is_empty or p.area <= 0:
            continue
        if not p.interiors:
            out.append(p)
            continue
        hole = shapely.Polygon(p.interiors[0])
        x = hole.representative_point().x
        x0, y0, x1, y1 = p.bounds
        pad = 1.0 + (x1 - x0) + (y1 - y0)
        for half in (box(x0 - pad, y0 - pad, x, y1 + pad), box(x, y0 - pad, x1 + pad, y1 + pad)):
            piece = p.intersection(half)
            todo.extend(_polygons(piece))
    return out


def _polygons(geom) -> list:
    """The polygons of any shapely geometry (lines and points dropped)."""
    if geom.is_empty:
        return []
    if geom.geom_type == "Polygon":
        return [geom]
    if hasattr(geom, "geoms"):
        return [q for g in geom.geoms for q in _polygons(g)]
    return []


def free_space_to_obstacles(free, bounds, *, min_area: float = 1e-10) -> list[PolygonObstacle]:
    """Obstacles = ``bounds`` box minus the shapely region ``free``, as simple polygons.

    Pieces with area below ``min_area`` (numerical slivers) are dropped.
    """
    import shapely
    from shapely.geometry import box

    rest = box(*bounds).difference(free)
    rest = shapely.make_valid(rest) if not rest.is_valid else rest
    out = []
    for p in _polygons(rest):
        for q in split_holes(p):
            q = shapely.Polygon(q.exterior).simplify(0.0)
            if q.area < min_area:
                continue
            q = shapely.geometry.polygon.orient(q, 1.0)
            verts = tuple((float(x), float(y)) for x, y in np.asarray(q.exterior.coords)[:-1])
            if len(verts) >= 3 and shapely.Polygon(verts).is_valid:
                out.append(PolygonObstacle(verts))
            else:  # pragma: no cover - cut further where a ring touches itself
                for t in _polygons(shapely.make_valid(shapely.Polygon(verts))):
                    vs = tuple((float(x), float(y)) for x, y in np.asarray(t.exterior.coords)[:-1])
                    if t.area >= min_area and len(vs) >= 3:
                        out.append(PolygonObstacle(vs))
    return out


def stgcs_world(env: str, data_dir=None):
    """``(bounds, obstacles, robot_radius)`` of ST-GCS map ``env`` (see the module notes)."""
    import shapely

    envs = _environments(data_dir)
    if env not in envs:
        raise ScenarioError(f"stgcs: unknown map {env!r} (maps: {', '.join(sorted(envs))})")
    e = envs[env]
    r = float(e["robot_radius"])
    lb, ub = np.asarray(e["bounds_lb"], float), np.asarray(e["bounds_ub"], float)
    grow = r + _SLACK
    bounds = (float(lb[0] - grow), float(lb[1] - grow), float(ub[0] + grow), float(ub[1] + grow))
    cspace = shapely.unary_union([shapely.Polygon(p).buffer(0) for p in e["cspace_convex_polygons"]])
    # Round joins drawn circumscribed: a chord of a fillet spanning angle a lies at distance d cos(a/2)
    # from the corner. GEOS rounds the number of chords of a fillet to the nearest integer, so a
    # chord spans less than 2 quanta (pi / (2 quad_segs) each); d = r / cos(quantum) keeps every
    # chord at least r (+ slack) away from C.
    d = r / math.cos(math.pi / (2 * _QUAD_SEGS)) + _SLACK
    free = cspace.buffer(d, quad_segs=_QUAD_SEGS)
    return bounds, tuple(free_space_to_obstacles(free, bounds)), r


@lru_cache(maxsize=8)
def _world_cached(env: str, data_dir_key: str):
    return stgcs_world(env, data_dir_key)


# --------------------------------------------------------------------------- instances
def load_stgcs(env_name: str, n_robots: int, seed: int, *, data_dir=None, goal_radius: float | None = None,
               dt: float = 0.1, semantic: bool = True) -> Scenario:
    """The ST-GCS instance ``(env_name, n_robots, seed)`` as a :class:`Scenario`.

    Parameters
    ----------
    env_name : ``"empty2d"``, ``"simple2d"`` or ``"complex2d"``
    n_robots : 1 .. 10
    seed : 0 .. 11
    goal_radius : reached-goal tolerance (inf-norm); default the robot radius
        (ST-GCS itself ends exactly at the goal).
    dt : sampling step of the scenario.
    semantic : run :func:`~stlplan.scenario.check_semantics` on the result.

    Raises
    ------
    ScenarioError
        Unknown map or instance, unreadable data, or an invalid instance.
    """
    probs = _problems(env_name, data_dir) if env_name in STGCS_ENVS else None
    if probs is None:
        raise ScenarioError(f"stgcs: unknown map {env_name!r} (maps: {', '.join(STGCS_ENVS)})")
    insts = probs.get(str(int(n_robots)))
    if insts is None:
        raise ScenarioError(f"stgcs: {env_name} has no instances with {n_robots} robots "
                            f"(sizes: {', '.join(sorted(probs, key=int))})")
    index = next((k for k, p in enumerate(insts) if int(p["seed"]) == int(seed)), None)
    if index is None:
        raise ScenarioError(f"stgcs: {env_name} n={n_robots} has no seed {seed}")
    inst = insts[index]
    ddir = str(stgcs_data_dir(data_dir))
    bounds, obstacles, r = _world_cached(env_name, ddir)
    vlimit = float(inst["vlimit"])
    dyn = SingleIntegrator(v_max=vlimit, norm="inf")
    starts, goals, t0s = inst["starts"], inst["goals"], inst.get("t0s") or [0.0] * len(inst["starts"])
    if not (len(starts) == len(goals) == len(t0s) == int(n_robots)):
        raise ScenarioError(f"stgcs: {env_name} n={n_robots} seed={seed}: starts, goals and t0s disagree")
    robots = tuple(
        Robot(f"r{i}", (float(s[0]), float(s[1]), 0.0), (float(g[0]), float(g[1])), "disc", r, float(t0), dyn)
        for i, (s, g, t0) in enumerate(zip(starts, goals, t0s)))
    dynamic = []
    for ob in inst.get("dynamic_obstacles") or []:
        ts, te = float(ob["t_start"]), float(ob["t_end"])
        x0 = (float(ob["x0"][0]), float(ob["x0"][1]))
        xt = (float(ob["xt"][0]), float(ob["xt"][1]))
        if te > ts:
            times, points = (ts, te), (x0, xt)
        else:  # a jump: it stands at x0, then at xt
            times, points = (ts,), (xt,)
        dynamic.append(DynamicObstacle(CircleObstacle((0.0, 0.0), float(ob["radius"])), times, points))
    meta = {
        "source": "stgcs",
        "stgcs": {"env": env_name, "n_agents": int(n_robots), "seed": int(seed), "index": index,
                  "vlimit": vlimit, "tmax": float(inst["tmax"]), "robot_radius": r},
        "conversion": {"free_space": "cspace_convex_polygons grown by robot_radius", "slack_m": _SLACK,
                       "cost": "per robot: arrival time - start_time (as in results.json)"},
    }
    sc = Scenario(
        name=f"stgcs-{env_name}-n{int(n_robots)}-s{int(seed)}",
        bounds=bounds,
        robots=robots,
        obstacles=obstacles,
        dynamic_obstacles=tuple(dynamic),
        dt=float(dt),
        horizon=float(inst["tmax"]),
        goal_radius=float(r if goal_radius is None else goal_radius),
        epsilon=0.0,
        spec=None,
        meta=meta,
    )
    if semantic:
        check_semantics(sc)
    return sc
