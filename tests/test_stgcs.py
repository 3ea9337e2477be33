"""ST-GCS (baselines_gcs): free-space decomposition, the space-time graph's shortest paths, reservations,
the single-robot planner and the PBS / SP / RP teams over it, verified by stlplan.verify."""

from __future__ import annotations

import math

import numpy as np
import pytest
import shapely

from baselines_gcs.convex import convex_pieces, free_region, known_pieces
from baselines_gcs.gcs import GCSOptions, SpaceTimeGraph, swept_polytope
from baselines_gcs.planner import compress
from stlplan.constraints import ConstraintSet, MovingFootprint
from stlplan.errors import ParameterError
from stlplan.geometry import World
from stlplan.planners import make_planner
from stlplan.result import Status
from stlplan.scenario import scenario_from_dict
from stlplan.verify import verify

SI2 = {"model": "single_integrator", "v_max": 1.0, "norm": "2"}


def _scenario(robots, obstacles=(), bounds=(0, 0, 6, 3), horizon=30.0, **more):
    return scenario_from_dict({"format": "stlplan.scenario/1", "name": "t", "bounds": list(bounds),
                               "obstacles": list(obstacles), "robots": robots, "dt": 0.1, "horizon": horizon,
                               "goal_radius": 0.05, **more})


def _robot(name, start, goal, size=0.2, shape="disc", **more):
    return {"name": name, "start": list(start), "goal": list(goal), "shape": shape, "size": size,
            "dynamics": SI2, **more}


DOOR = [{"type": "box", "center": [3.0, 0.6], "size": [0.2, 1.2]},
        {"type": "box", "center": [3.0, 2.4], "size": [0.2, 1.2]}]  # a door 0.6 m wide at y in [1.2, 1.8]


# --------------------------------------------------------------------------- decomposition
@pytest.mark.parametrize("shape", ["box", "disc"])
def test_decomposition_covers_the_free_space_and_no_obstacle(shape):
    obs = [{"type": "box", "center": [2.0, 1.0], "size": [0.6, 0.4]},
           {"type": "circle", "center": [4.0, 2.0], "radius": 0.4},
           {"type": "polygon", "vertices": [[0.5, 2.0], [1.5, 2.0], [1.0, 2.8], [1.0, 2.3]]}]
    sc = _scenario([_robot("a", (0.5, 0.5), (5.5, 0.5), shape=shape)], obs)
    free = free_region(sc, shape, 0.2)
    pieces = convex_pieces(free)
    polys = [shapely.Polygon(p) for p in pieces]
    for p in polys:  # convex, and together exactly the free region
        assert p.is_valid and abs(p.convex_hull.area - p.area) < 1e-9
    union = shapely.unary_union(polys)
    assert union.symmetric_difference(free).area < 1e-9
    assert sum(p.area for p in polys) == pytest.approx(free.area, rel=1e-9)  # they overlap on edges only
    # no footprint centred in a piece touches an obstacle or leaves the bounds
    pts = np.concatenate([np.asarray(shapely.Polygon(p).exterior.coords) for p in pieces])
    pts = np.concatenate([pts, np.array([q.representative_point().coords[0] for q in polys])])
    assert np.min(World(sc).clearance(pts, shape, 0.2)) > -1e-9
    # and it loses little room: a point clear by more than the circle's polygon error (32 sides: 0.5 % of
    # its grown radius) is free; a free point is clear (the exact clearance of stlplan.geometry)
    rng = np.random.default_rng(1)
    P = np.c_[rng.uniform(0, 6, 20000), rng.uniform(0, 3, 20000)]
    c = World(sc).clearance(P, shape, 0.2)
    inside = shapely.contains_xy(free.buffer(1e-9), P[:, 0], P[:, 1])
    assert np.all(inside[c > 0.005]) and np.all(c[inside] > -1e-6)


def test_imported_map_keeps_its_free_space():
    from stlplan.errors import ScenarioError
    from stlplan.importers import load_stgcs, stgcs_data_dir

    try:
        stgcs_data_dir()
    except ScenarioError:  # the ST-GCS data ship in ../shared beside a checkout, not with the package
        pytest.skip("ST-GCS anchor data (shared/anchors/stgcs) not found beside this checkout")
    sc = load_stgcs("simple2d", 1, 0)
    rb = sc.robots[0]
    known = shapely.unary_union([shapely.Polygon(p) for p in known_pieces(sc, rb)])
    generic = free_region(sc, rb.shape, rb.size)
    # the world the importer made gives the robot the published room back (up to the polygons of round joins)
    assert generic.area == pytest.approx(known.area, rel=0.01)
    assert known.difference(generic).area < 0.005 * known.area
    # and the published room is clear in that world
    pts = np.concatenate([np.asarray(shapely.Polygon(p).exterior.coords) for p in known_pieces(sc, rb)])
    assert np.min(World(sc).clearance(pts, rb.shape, rb.size)) > -1e-9


# --------------------------------------------------------------------------- the space-time graph
def _box_graph(v_max=1.0, norm="2"):
    g = SpaceTimeGraph.lift([np.array([[0, 0], [2, 0], [2, 1], [0, 1.0]]), np.array([[2, 0], [4, 0], [4, 1], [2, 1.0]])],
                            20.0, v_max, norm)
    g.connect([(0, 1)])
    return g


@pytest.mark.parametrize("solver", ["clarabel", "cvxpy"])
def test_relaxation_and_rounding_find_the_straight_path(solver):
    g = _box_graph()
    sol = g.solve_shortest_path((0.2, 0.3, 1.0), (3.8, 0.7), 0.0, GCSOptions(solver=solver, rounding="random"))
    assert sol
    d = math.hypot(3.6, 0.4)
    assert sol.points[-1, 2] == pytest.approx(1.0 + d, abs=1e-6)  # arrival: start time + distance / speed
    P = sol.points[:, :2]
    u = np.array([3.6, 0.4]) / d
    off = (P - [0.2, 0.3]) @ np.array([-u[1], u[0]])
    assert np.max(np.abs(off)) < 1e-4  # every breakpoint on the straight line (time is 2nd order in it)
    assert sol.stats["relaxation_cost"] <= sol.cost + 1e-6


def test_the_exact_program_agrees_on_a_linear_case():
    g = _box_graph(norm="inf")
    a = g.solve_shortest_path((0.2, 0.3, 0.0), (3.8, 0.7), 0.0, GCSOptions())
    b = g.solve_shortest_path((0.2, 0.3, 0.0), (3.8, 0.7), 0.0, GCSOptions(convex_relaxation=False))
    assert a and b and a.points[-1, 2] == pytest.approx(3.6, abs=1e-6) == b.points[-1, 2]
    with pytest.raises(ParameterError, match="convex_relaxation"):
        _box_graph().solve_shortest_path((0.2, 0.3, 0.0), (3.8, 0.7), 0.0, GCSOptions(convex_relaxation=False))


def test_exact_convex_decomposition_removes_exactly_the_reservation():
    g = _box_graph()
    foot = np.array([[-0.3, -0.3], [0.3, -0.3], [0.3, 0.3], [-0.3, 0.3]])
    A, b = swept_polytope(foot, (1.0, 0.5), 2.0, (3.0, 0.5), 4.0)
    assert g.subtract(A, b, np.r_[0.7, 0.2, 2.0], np.r_[3.3, 0.8, 4.0]) == 2
    rng = np.random.default_rng(0)
    Z = np.c_[rng.uniform(0, 4, 4000), rng.uniform(0, 1, 4000), rng.uniform(0, 20, 4000)]
    inside_O = np.all(Z @ A.T <= b + 1e-12, axis=1)
    covered = np.zeros(len(Z), bool)
    for k in g.alive():
        covered |= np.all(Z @ g.A[k].T <= g.b[k] + 1e-9, axis=1)
    strict = np.all(Z @ A.T < b - 1e-3, axis=1)
    assert not np.any(covered & strict)  # no piece reaches into the reservation
    far = np.min(b - Z @ A.T, axis=1) < -2e-3  # and every point clearly outside it is still covered
    assert np.all(covered[far & ~inside_O])


def test_compress_keeps_the_breakpoints():
    t = np.arange(0, 3.01, 0.1)
    xy = np.c_[np.minimum(t, 1.0), np.maximum(t - 2.0, 0.0)]
    tc, xc = compress(t, xy)
    assert tc.tolist() == pytest.approx([0.0, 1.0, 2.0, 3.0])
    assert np.allclose(np.c_[np.interp(t, tc, xc[:, 0]), np.interp(t, tc, xc[:, 1])], xy)


# --------------------------------------------------------------------------- the planner
def test_robot_waits_for_a_reserved_crossing_robot():
    sc = _scenario([_robot("a", (0.5, 1.5), (5.5, 1.5))], DOOR)
    free = make_planner("stgcs").plan(sc.robots[0], sc, seed=0, time_limit=30)
    assert free and free.arrival == pytest.approx(5.0, abs=1e-3)
    # another robot crosses the door from below during [2, 4] s (in it at 3 s, when this one would be there)
    t = np.array([0.0, 2.0, 4.0])
    xy = np.array([[3.0, 0.3], [3.0, 0.3], [3.0, 2.7]])
    cs = ConstraintSet([MovingFootprint("b", t, xy, "disc", 0.2)])
    lp = make_planner("stgcs").plan(sc.robots[0], sc, cs, seed=0, time_limit=30)
    assert lp, lp.message
    assert lp.arrival > free.arrival + 0.3  # it lets the other pass first
    assert np.min(cs.clearance(lp.xy, lp.t, "disc", 0.2)) > 0.0
    # between samples too: the samples hold every breakpoint, so a fine resampling stays clear
    tf = np.linspace(0, lp.arrival, 5000)
    pf = np.c_[np.interp(tf, lp.t, lp.xy[:, 0]), np.interp(tf, lp.t, lp.xy[:, 1])]
    assert np.min(cs.clearance(pf, tf, "disc", 0.2)) > 0.0
    assert np.all(np.diff(lp.t) <= sc.dt + 1e-9)


@pytest.mark.parametrize("planner", ["pbs-stgcs", "sp-stgcs", "rp-stgcs"])
def test_two_robot_swap_through_a_doorway(planner):
    sc = _scenario([_robot("a", (1.0, 1.5), (5.0, 1.5)), _robot("b", (5.0, 1.5), (1.0, 1.5))], DOOR)
    res = make_planner(planner).solve(sc, seed=0, time_limit=60)
    assert res.status == Status.SOLVED, res.message
    rep = verify(sc, res)
    assert rep.success, rep.problems
    arr = sorted(tr.duration for tr in res.trajectories)
    assert arr[0] >= 4.0 - 1e-6 and arr[1] > 4.0 + 0.3  # one goes straight, the other has to wait or detour
    if planner == "pbs-stgcs":
        assert res.stats["ct_nodes"] >= 3 and res.stats["priorities"] == 1  # it branched on the door conflict
    tot = res.stats["low_level_totals"]  # the graphs and solve times of the team's calls, summed
    assert tot["vertices"] >= res.stats["low_level_calls"] and tot["edges"] > 0
    assert 0 < tot["relaxation_s"] + tot["rounding_s"] <= tot["solve_s"] + 1e-9


def test_start_times_and_moving_obstacles_are_reservations():
    sc = _scenario([_robot("a", (1.0, 1.5), (5.0, 1.5)), _robot("b", (5.0, 1.5), (1.0, 1.5), start_time=2.0)],
                   DOOR, dynamic_obstacles=[{"type": "circle", "radius": 0.2,
                                             "waypoints": [[0.0, [3.0, 0.3]], [1.0, [3.0, 0.3]], [3.0, [3.0, 2.7]]]}])
    res = make_planner("pbs-stgcs").solve(sc, seed=0, time_limit=60)
    assert res.status == Status.SOLVED, res.message
    assert verify(sc, res).success


def test_bad_options_are_refused():
    with pytest.raises(ParameterError, match="max_rounded_paths"):
        GCSOptions(max_rounded_paths=0)
    with pytest.raises(ParameterError, match="solver"):
        GCSOptions(solver="gurobi")
    with pytest.raises(ParameterError, match="rounding"):
        make_planner("stgcs", **{"gcs.rounding": "best"})
    with pytest.raises(ParameterError, match="decomposition"):
        make_planner("stgcs", decomposition="grid")
    with pytest.raises(ParameterError, match="margin"):
        make_planner("stgcs", margin=-1.0)
    with pytest.raises(ParameterError, match="max_nodes"):
        make_planner("pbs-stgcs", max_nodes=0)


def test_timeout_on_time():
    import time

    sc = _scenario([_robot("a", (1.0, 1.5), (5.0, 1.5)), _robot("b", (5.0, 1.5), (1.0, 1.5))], DOOR)
    t = time.perf_counter()
    res = make_planner("pbs-stgcs").solve(sc, seed=0, time_limit=0.02)
    assert res.status == Status.TIMEOUT and time.perf_counter() - t < 2.0
    lp = make_planner("stgcs").plan(sc.robots[0], sc, ConstraintSet([MovingFootprint(
        "b", np.array([0.0, 3.0, 6.0]), np.array([[3.0, 0.3], [3.0, 0.3], [3.0, 2.7]]), "disc", 0.2)]),
        seed=0, time_limit=1e-4)
    assert lp.status == Status.TIMEOUT
