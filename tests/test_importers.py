"""Tests of stlplan.importers: the ST-GCS benchmark as scenarios.

Every one of the 360 instances imports and passes check_semantics; starts,
goals, departure times, speed limits and moving discs are carried over
unchanged; the obstacles leave a disc robot free exactly where ST-GCS's
configuration space lets its centre be; ids map back to results.json.
"""

import json
import math

import numpy as np
import pytest
import shapely

from stlplan.errors import ScenarioError
from stlplan.geometry import World
from stlplan.importers import (
    STGCS_ENVS,
    free_space_to_obstacles,
    load_stgcs,
    split_holes,
    stgcs_data_dir,
    stgcs_instances,
    stgcs_world,
)
from stlplan.scenario import PolygonObstacle, SingleIntegrator, scenario_from_dict, scenario_to_dict

try:
    DATA = stgcs_data_dir()
except ScenarioError:  # the ST-GCS data ship in ../shared beside a checkout, not with the package
    pytest.skip("ST-GCS anchor data (shared/anchors/stgcs) not found beside this checkout", allow_module_level=True)


def _json(name):
    return json.loads((DATA / name).read_text())


PROBLEMS = {env: _json(f"problems_{env}.json")["problems"] for env in STGCS_ENVS}
ENVS = _json("environments.json")["environments"]


def test_instance_list():
    inst = stgcs_instances()
    assert len(inst) == 360 and len(set(inst)) == 360
    assert {e for e, _, _ in inst} == set(STGCS_ENVS)
    assert {n for _, n, _ in inst} == set(range(1, 11)) and {s for _, _, s in inst} == set(range(12))


def test_every_instance_imports_validates_and_keeps_its_data():
    failures = []
    for env, n, seed in stgcs_instances():
        try:
            sc = load_stgcs(env, n, seed)  # runs check_semantics
        except ScenarioError as e:  # pragma: no cover - reported below
            failures.append((env, n, seed, str(e)))
            continue
        idx = sc.meta["stgcs"]["index"]
        raw = PROBLEMS[env][str(n)][idx]
        assert raw["seed"] == seed and sc.meta["stgcs"] == {
            "env": env, "n_agents": n, "seed": seed, "index": idx, "vlimit": raw["vlimit"],
            "tmax": raw["tmax"], "robot_radius": ENVS[env]["robot_radius"]}
        assert sc.n_robots == n and sc.horizon == raw["tmax"] and sc.epsilon == 0.0
        for r, s, g, t0 in zip(sc.robots, raw["starts"], raw["goals"], raw["t0s"]):
            assert r.start[:2] == tuple(s) and r.goal == tuple(g) and r.start_time == t0
            assert r.shape == "disc" and r.size == ENVS[env]["robot_radius"]
            assert r.dynamics == SingleIntegrator(raw["vlimit"], "inf")
        assert len(sc.dynamic_obstacles) == len(raw["dynamic_obstacles"])
        for d, rd in zip(sc.dynamic_obstacles, raw["dynamic_obstacles"]):
            assert d.shape.radius == rd["radius"]
            assert d.times == (rd["t_start"], rd["t_end"])
            assert d.points == (tuple(rd["x0"]), tuple(rd["xt"]))
    assert failures == []


@pytest.mark.parametrize("env", STGCS_ENVS)
def test_round_trip(env):
    sc = load_stgcs(env, 5, 3)
    back = scenario_from_dict(json.loads(json.dumps(scenario_to_dict(sc))))
    assert back == sc and back.meta == sc.meta


def test_results_json_lookup():
    results = _json("results.json")["results"]
    sc = load_stgcs("complex2d", 2, 4)
    m = sc.meta["stgcs"]
    costs = results[m["env"]]["PBS+STGCS"][str(m["n_agents"])]["costs_per_instance"][m["index"]]
    assert len(costs) == sc.n_robots


def _cspace(env):
    return shapely.unary_union([shapely.Polygon(p).buffer(0) for p in ENVS[env]["cspace_convex_polygons"]])


@pytest.mark.parametrize("env", STGCS_ENVS)
def test_free_exactly_on_the_configuration_space(env):
    """A disc of robot_radius is clear wherever ST-GCS lets its centre be, and blocked well outside."""
    sc = load_stgcs(env, 1, 0)
    r = ENVS[env]["robot_radius"]
    w = World(sc)
    C = _cspace(env)
    rng = np.random.default_rng(0)
    lb, ub = np.array(ENVS[env]["bounds_lb"]), np.array(ENVS[env]["bounds_ub"])
    P = rng.uniform(lb, ub, (20000, 2))
    inside = shapely.contains_xy(C, P[:, 0], P[:, 1])
    clear = w.clearance(P, "disc", r)
    assert inside.sum() > 1000
    assert np.all(clear[inside] > 0)
    # the border of C itself, corners included, is (just) clear
    dense = shapely.segmentize(C, 0.005)
    border = np.vstack([np.asarray(dense.exterior.coords)] + [np.asarray(h.coords) for h in dense.interiors])
    assert np.all(w.clearance(border, "disc", r) > 0)
    # far from C (beyond 2 r: corners of the obstacles are rounded off by at most that) is blocked
    far = C.buffer(2 * r)
    out = ~shapely.contains_xy(far, P[:, 0], P[:, 1])
    if out.any():
        assert np.all(clear[out] < 0)
    # every obstacle is a simple polygon inside the bounds
    bounds = shapely.box(*sc.bounds).buffer(1e-9)
    for o in sc.obstacles:
        assert isinstance(o, PolygonObstacle)
        g = shapely.Polygon(o.vertices())
        assert g.is_valid and g.area > 0 and bounds.contains(g) and not g.interiors


def test_maps_match_their_drawn_obstacles():
    """ST-GCS's own wall polygons (drawing only) lie inside our obstacles, up to their 0.05 m rounding."""
    for env in ("simple2d", "complex2d"):
        _, obstacles, _ = stgcs_world(env)
        ours = shapely.union_all([shapely.Polygon(o.vertices()) for o in obstacles]).buffer(1e-6)
        for poly in ENVS[env]["static_obstacle_polygons"]:
            theirs = shapely.Polygon(poly).intersection(shapely.box(0, 0, *ENVS[env]["bounds_ub"]))
            assert theirs.difference(ours).area < 0.02 * theirs.area


def test_empty2d_is_open():
    _, obstacles, r = stgcs_world("empty2d")
    assert r == 0.01
    assert sum(shapely.Polygon(o.vertices()).area for o in obstacles) < 4 * r * r  # only corner crumbs


def test_split_holes():
    outer = shapely.box(0, 0, 10, 10)
    holes = [shapely.box(2, 2, 3, 3), shapely.box(6, 5, 8, 8), shapely.Point(4, 7).buffer(0.5)]
    poly = outer.difference(shapely.union_all(holes))
    assert len(poly.interiors) == 3
    pieces = split_holes(poly)
    assert all(not p.interiors for p in pieces)
    assert sum(p.area for p in pieces) == pytest.approx(poly.area)
    assert shapely.union_all(pieces).symmetric_difference(poly).area < 1e-9


def test_free_space_to_obstacles_with_an_island_of_free_space():
    """Free space strictly inside the bounds: the obstacle is a frame (a polygon with a hole), cut up."""
    free = shapely.box(2, 2, 8, 8)
    obs = free_space_to_obstacles(free, (0, 0, 10, 10))
    assert len(obs) >= 2
    union = shapely.union_all([shapely.Polygon(o.vertices()) for o in obs])
    assert union.area == pytest.approx(100 - 36)
    assert union.symmetric_difference(shapely.box(0, 0, 10, 10).difference(free)).area < 1e-9


def test_unknown_instances():
    with pytest.raises(ScenarioError, match="unknown map"):
        load_stgcs("maze2d", 1, 0)
    with pytest.raises(ScenarioError, match="no instances with 11 robots"):
        load_stgcs("empty2d", 11, 0)
    with pytest.raises(ScenarioError, match="no seed 12"):
        load_stgcs("empty2d", 1, 12)
    with pytest.raises(ScenarioError, match="data not found"):
        stgcs_data_dir("/nonexistent")


def test_options():
    sc = load_stgcs("simple2d", 2, 0, goal_radius=0.1, dt=0.05)
    assert sc.goal_radius == 0.1 and sc.dt == 0.05
    assert load_stgcs("simple2d", 2, 0).goal_radius == 0.05
    assert math.isclose(sc.bounds[0], -0.05, abs_tol=1e-5)
