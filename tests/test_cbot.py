"""cBOT: solves and is safe, escapes a bugtrap, waits for a time-indexed constraint, deterministic."""

import math

import numpy as np
import pytest

from stlplan.constraints import ConstraintSet, MovingFootprint
from stlplan.dynamics import rollout_commands
from stlplan.geometry import World, shortest_path_length
from stlplan.planners import make_planner
from stlplan.result import Status
from stlplan.scenario import scenario_from_dict


def _scenario(**kw):
    doc = {"format": "stlplan.scenario/1", "name": "t", "bounds": [0, 0, 10, 10],
           "robots": [{"name": "a", "start": [1, 1, 0], "goal": [9, 9], "size": 0.2}],
           "horizon": 60, "goal_radius": 0.3, "epsilon": 0.05}
    doc.update(kw)
    return scenario_from_dict(doc)


def _check_plan(sc, lp, cons=None):
    """Independent checks of a low-level plan: dynamics, limits, clearance, goal, rest."""
    r = sc.robots[0]
    lim = r.dynamics
    S, t = lp.states, lp.t
    assert np.allclose(np.diff(t), sc.dt)
    assert np.allclose(S[0, :3], r.start) and S[0, 3] == 0 and S[0, 4] == 0
    assert np.all(S[:, 3] >= lim.v_min - 1e-9) and np.all(S[:, 3] <= lim.v_max + 1e-9)
    assert np.all(np.abs(S[:, 4]) <= lim.omega_max + 1e-9)
    assert np.all(np.abs(np.diff(S[:, 3])) <= lim.a_max * sc.dt + 1e-9)
    assert np.all(np.abs(np.diff(S[:, 4])) <= lim.alpha_max * sc.dt + 1e-9)
    # positions follow the unicycle (trapezoid rule on samples)
    h = sc.dt
    dx = np.diff(S[:, 0]) - h / 2 * (S[:-1, 3] * np.cos(S[:-1, 2]) + S[1:, 3] * np.cos(S[1:, 2]))
    assert np.max(np.abs(dx)) < 2e-3
    assert S[-1, 3] == 0.0 and S[-1, 4] == 0.0
    assert np.max(np.abs(S[-1, :2] - r.goal_xy)) <= sc.goal_radius
    # densified clearance (between samples too)
    f = np.linspace(0, 1, 6)[:, None, None]
    P = (S[:-1, None, :2] * (1 - f.transpose(1, 0, 2)) + S[1:, None, :2] * f.transpose(1, 0, 2)).reshape(-1, 2)
    assert World(sc).clearance(P, r.shape, r.size).min() > sc.epsilon
    if cons is not None:
        tt = (t[:-1, None] * (1 - f[:, :, 0].T) + t[1:, None] * f[:, :, 0].T).reshape(-1)
        assert cons.clearance(P, tt, r.shape, r.size).min() > 0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_open_field_short_and_valid(seed):
    sc = _scenario(obstacles=[{"type": "box", "center": [5, 5], "size": [2, 2]}])
    lp = make_planner("cbot").plan(sc.robots[0], sc, seed=seed, deadline=10.0)
    assert lp.status == Status.SOLVED
    _check_plan(sc, lp)
    r = sc.robots[0]
    lb = shortest_path_length(sc, r.start_xy, r.goal_xy, r.shape, r.size)
    assert lp.path_length() <= 1.25 * lb


def test_bugtrap_escape():
    # a U opening to the right; the robot starts inside, the goal lies behind the closed back
    walls = [{"type": "box", "center": [5, 3.5], "size": [5, 0.4]},
             {"type": "box", "center": [5, 6.5], "size": [5, 0.4]},
             {"type": "box", "center": [2.7, 5], "size": [0.4, 3.4]}]
    sc = _scenario(obstacles=walls, robots=[{"name": "a", "start": [4.0, 5.0, math.pi], "goal": [0.8, 5.0],
                                            "size": 0.2}])
    lp = make_planner("cbot").plan(sc.robots[0], sc, seed=0, deadline=20.0)
    assert lp.status == Status.SOLVED
    _check_plan(sc, lp)
    assert lp.states[:, 0].max() > 7.3  # it left through the opening on the right


def test_waits_for_time_indexed_constraint():
    # a one-lane corridor blocked by another robot's footprint during [0, 8] s: the only plan waits
    sc = _scenario(bounds=[0, 0, 10, 1.2], robots=[{"name": "a", "start": [1, 0.6, 0], "goal": [9, 0.6],
                                                    "size": 0.2}], horizon=40, epsilon=0.0)
    other = MovingFootprint("b", np.array([0.0, 8.0]), np.array([[5, 0.6], [5, 0.6]]), "box", 0.2, 0.0, 8.0)
    cons = ConstraintSet([other])
    lp = make_planner("cbot").plan(sc.robots[0], sc, cons, seed=1, deadline=20.0)
    assert lp.status == Status.SOLVED
    _check_plan(sc, lp, cons)
    assert lp.arrival > 8.0
    assert np.interp(8.0, lp.t, lp.xy[:, 0]) < 5.0 - 0.4  # still behind the blocker at t = 8


def test_deterministic_for_a_seed():
    sc = _scenario(obstacles=[{"type": "circle", "center": [5, 5], "radius": 1.5}])
    a = make_planner("cbot").plan(sc.robots[0], sc, seed=7, deadline=10.0)
    b = make_planner("cbot").plan(sc.robots[0], sc, seed=7, deadline=10.0)
    assert a and b and np.array_equal(a.states, b.states)


def test_timeout_is_honoured():
    # the goal is walled in: no plan exists, the planner must stop on time
    ring = [{"type": "box", "center": [9, 7.9], "size": [2.4, 0.4]}, {"type": "box", "center": [7.9, 9], "size": [0.4, 2.4]}]
    sc = _scenario(obstacles=ring, robots=[{"name": "a", "start": [1, 1, 0], "goal": [9.2, 9.2], "size": 0.2}])
    import time

    t0 = time.perf_counter()
    lp = make_planner("cbot").plan(sc.robots[0], sc, seed=0, deadline=0.5)
    assert time.perf_counter() - t0 < 1.5
    assert lp.status in (Status.TIMEOUT, Status.FAILED)


def test_start_time_holds_at_start():
    sc = _scenario(robots=[{"name": "a", "start": [1, 1, 0.7], "goal": [5, 5], "size": 0.2, "start_time": 3.0}])
    lp = make_planner("cbot").plan(sc.robots[0], sc, seed=0, deadline=10.0)
    assert lp
    held = lp.t <= 3.0 + 1e-9
    assert np.allclose(lp.states[held, :2], [1, 1]) and np.all(lp.states[held, 3] == 0)


def test_rollouts_numba_match_numpy():
    from stlplan.scenario import Unicycle

    rng = np.random.default_rng(0)
    S0 = np.array([0.3, -0.2, 0.4, 0.5, 0.1])
    cmd = rng.uniform([0, -0.7], [1, 0.7], (50, 2))
    a = rollout_commands(S0, cmd, 15, 0.1, Unicycle())
    b = rollout_commands(S0, cmd, 15, 0.1, Unicycle(), backend="numpy")
    assert np.max(np.abs(a - b)) < 1e-12
    # commands beyond the velocity limits (clipped) and one start state per command
    cmd = rng.uniform([-1, -3], [3, 3], (50, 2))
    S = np.column_stack([rng.uniform(-1, 1, (50, 3)), rng.uniform(0, 1, 50), rng.uniform(-0.5, 0.5, 50)])
    a = rollout_commands(S, cmd, 15, 0.1, Unicycle())
    b = rollout_commands(S, cmd, 15, 0.1, Unicycle(), backend="numpy")
    assert np.max(np.abs(a - b)) < 1e-12 and np.ptp(a[:, 0, 0]) > 1.0
    with pytest.raises(ValueError, match="S0"):
        rollout_commands(S[:2], cmd, 3, 0.1, Unicycle())


def test_steer_to_rests_in_tolerance_within_limits():
    from stlplan.dynamics import rk4_step, steer_to
    from stlplan.scenario import Unicycle

    lim = Unicycle()
    for S0, goal in (([0, 0, 0, 0, 0], [3, 2]), ([1, 1, 2.5, 0.6, 0.3], [-1, 0.5]), ([0, 0, 0, 0, 0], [0.3, 0])):
        X = steer_to(np.array(S0, float), goal, 0.1, lim, 0.1, 400)
        assert X is not None and np.allclose(X[0], S0)
        assert np.max(np.abs(X[-1, :2] - goal)) <= 0.1 and X[-1, 3] == 0.0 and X[-1, 4] == 0.0
        assert np.all(X[:, 3] >= lim.v_min) and np.all(X[:, 3] <= lim.v_max)
        assert np.all(np.abs(X[:, 4]) <= lim.omega_max)
        a, al = np.diff(X[:, 3]) / 0.1, np.diff(X[:, 4]) / 0.1
        assert np.all(np.abs(a) <= lim.a_max + 1e-9) and np.all(np.abs(al) <= lim.alpha_max + 1e-9)
        # each step is the batched RK4 step with the accelerations it implies
        k = len(X) // 2
        nxt = rk4_step(X[k][None], a[k:k + 1], al[k:k + 1], 0.1)[0]
        assert np.allclose(nxt, X[k + 1], atol=1e-12)
    assert steer_to(np.zeros(5), [5, 0], 0.1, lim, 0.1, 20) is None  # too few steps to arrive


def test_costtogo_descent_matches_vectorized():
    from stlplan.costtogo import CostToGo

    sc = _scenario(obstacles=[{"type": "box", "center": [5, 5], "size": [2, 2]}])
    f = CostToGo.for_robot(sc, sc.robots[0], margin=0.01)
    P = np.random.default_rng(3).uniform(0, 10, (200, 2))
    val, hd = f.value_and_heading(P)
    one = np.array([f.descent(*p) for p in P])
    assert np.allclose(val, one[:, 0]) and np.allclose(np.cos(hd - one[:, 1]), 1.0)


def test_goal_connection_ends_plans_and_can_be_turned_off():
    sc = _scenario(obstacles=[{"type": "box", "center": [5, 5], "size": [2, 2]}])
    on = make_planner("cbot").plan(sc.robots[0], sc, seed=0, deadline=10.0)
    off = make_planner("cbot", connect_dist=0.0).plan(sc.robots[0], sc, seed=0, deadline=10.0)
    assert on and off
    _check_plan(sc, on)
    assert on.stats.get("connected") == 1 and on.stats["connects"] >= 1
    assert "connects" not in off.stats


def _blocked_warm():
    # a robot crosses the warm plan's path: 'b' drives down x = 5 from y = 9 at 1 m/s
    sc = _scenario(bounds=[0, 0, 10, 10], robots=[{"name": "a", "start": [1, 5, 0], "goal": [9, 5], "size": 0.2}])
    warm = make_planner("cbot").plan(sc.robots[0], sc, seed=0, deadline=10.0)
    t_mid = float(np.interp(5.0, warm.xy[:, 0], warm.t))
    tb = np.linspace(0, 10, 101)
    yb = 5.0 + (t_mid - tb) * 1.0
    other = MovingFootprint("b", tb, np.column_stack([np.full_like(tb, 5.0), yb]), "box", 0.2, 0.0, 10.0, 0.1)
    return sc, warm, ConstraintSet([other])


def test_warm_plan_blocked_early_waits_at_the_start():
    sc, warm, cons = _blocked_warm()
    assert cons.clearance(warm.xy, warm.t, "box", 0.2).min() <= 0  # the warm plan collides
    lp = make_planner("cbot").plan(sc.robots[0], sc, cons, seed=1, deadline=10.0, warm=warm)
    assert lp and lp.stats["warm"].startswith("delayed by")
    m = len(lp.t) - len(warm.t)
    assert m > 0 and np.allclose(lp.states[:m + 1], warm.states[0]) and np.array_equal(lp.states[m:], warm.states)
    _check_plan(sc, lp, cons)
    off = make_planner("cbot", warm_wait=0.0).plan(sc.robots[0], sc, cons, seed=1, deadline=10.0, warm=warm)
    assert off and not off.stats["warm"].startswith("delayed")
    _check_plan(sc, off, cons)


@pytest.mark.parametrize("planner", ["cbot", "rrt"])
def test_parked_robot_is_not_run_over_between_waypoints(planner):
    """A moving obstacle whose only waypoints lie before and after the goal sweeps over the goal:
    the robot must not park in its way (the spot is checked between the obstacle's waypoints,
    with the obstacle's own speed as a between-samples margin)."""
    from stlplan.result import Result, Trajectory
    from stlplan.verify import verify

    sc = _scenario(robots=[{"name": "a", "start": [1.0, 5.0, 0.0], "goal": [3.0, 5.0], "size": 0.2}],
                   dynamic_obstacles=[{"type": "circle", "radius": 0.2,
                                       "waypoints": [[3.0, [3.0, 1.0]], [9.0, [3.0, 9.0]]]}])
    lp = make_planner(planner).plan(sc.robots[0], sc, seed=1, deadline=10.0)
    assert lp, lp.message
    rep = verify(sc, Result(sc.name, planner, Status.SOLVED, [Trajectory.from_states("a", lp.t, lp.states)]))
    assert rep.success, rep.problems
    assert lp.t[-1] > 5.5  # it cannot rest at the goal before the obstacle has passed (at t = 6 s)


@pytest.mark.parametrize("planner", ["cbot", "rrt", "stlcbot", "pprrt"])
@pytest.mark.parametrize("norm", ["2", "inf"])
def test_single_integrator_robots_are_planned_and_verified(planner, norm):
    """Single-integrator robots are planned through their agile unicycle stand-in and written as
    single-integrator trajectories that the verifier accepts (speed within v_max in their norm)."""
    from stlplan.dynamics import unicycle_stand_in
    from stlplan.verify import verify

    si = {"model": "single_integrator", "v_max": 0.8, "norm": norm}
    robots = [{"name": "a", "start": [1.0, 5.0], "goal": [8.0, 5.0], "dynamics": si}]
    if planner in ("stlcbot", "pprrt"):
        robots.append({"name": "b", "start": [8.0, 5.0], "goal": [1.0, 5.0], "dynamics": si})
    sc = _scenario(robots=robots, obstacles=[{"type": "box", "center": [4.5, 7.5], "size": [1.0, 4.0]}])
    stand_in = unicycle_stand_in(sc.robots[0], sc.dt)
    assert stand_in.dynamics.model == "unicycle" and stand_in.dynamics.v_max == 0.8
    res = make_planner(planner).solve(sc, seed=0, time_limit=20.0)
    assert res.status == Status.SOLVED, res.message
    assert all(tr.model == "single_integrator" and tr.theta is None for tr in res.trajectories)
    rep = verify(sc, res)
    assert rep.success, rep.problems


def _crossing_constraint():
    t = np.arange(0.0, 12.01, 0.1)
    xy = np.column_stack([np.clip(9.0 - t, 1.0, 9.0), np.clip(1.0 + t, 1.0, 9.0)])  # crosses the diagonal
    return ConstraintSet([MovingFootprint("b", t, xy, "box", 0.2, 0.0, math.inf, 0.1)])


def test_restarts_start_fresh_trees_within_the_budget():
    import time

    ring = [{"type": "box", "center": [9, 7.9], "size": [2.4, 0.4]}, {"type": "box", "center": [7.9, 9], "size": [0.4, 2.4]}]
    sc = _scenario(obstacles=ring, robots=[{"name": "a", "start": [1, 1, 0], "goal": [9.2, 9.2], "size": 0.2}])
    make_planner("cbot").plan(sc.robots[0], sc, seed=0, deadline=0.05)  # compiled before the clock starts
    t0 = time.perf_counter()
    lp = make_planner("cbot", restart_time=0.2).plan(sc.robots[0], sc, seed=0, deadline=1.0)
    assert time.perf_counter() - t0 < 1.5
    assert not lp and lp.stats["attempts"] >= 2
    # a solvable query: solved, checked, and the same plan again for the same seed
    sc = _scenario()
    cons = _crossing_constraint()
    a = make_planner("cbot", restart_time=0.5).plan(sc.robots[0], sc, cons, seed=3, deadline=10.0)
    b = make_planner("cbot", restart_time=0.5).plan(sc.robots[0], sc, cons, seed=3, deadline=10.0)
    assert a and a.stats["attempts"] >= 1
    _check_plan(sc, a, cons)
    if a.stats["attempts"] == b.stats["attempts"]:  # (a restart depends on the clock)
        assert np.array_equal(a.states, b.states)


def test_crowd_overrides_apply_from_crowd_min_constraints():
    sc = _scenario()
    cons = _crossing_constraint()
    r = sc.robots[0]
    crowded = make_planner("cbot", crowd={"lead_weight": 7.0, "lead_shape": "short"}, crowd_min=1)
    alike = make_planner("cbot", lead_weight=7.0, lead_shape="short", crowd={})
    plain = make_planner("cbot", crowd={})
    a = crowded.plan(r, sc, cons, seed=2, deadline=10.0)
    assert a and a.stats["crowd"] and np.array_equal(a.states, alike.plan(r, sc, cons, seed=2, deadline=10.0).states)
    # under fewer constraints than crowd_min: the planner's own parameters
    fewer = make_planner("cbot", crowd={"lead_weight": 7.0, "lead_shape": "short"}, crowd_min=2)
    c = fewer.plan(r, sc, cons, seed=2, deadline=10.0)
    assert c and "crowd" not in c.stats and np.array_equal(c.states, plain.plan(r, sc, cons, seed=2, deadline=10.0).states)


@pytest.mark.parametrize("kw, word", [({"crowd": {"nope": 1}}, "nope"), ({"crowd": {"lead_weight": "x"}}, "lead_weight"),
                                      ({"crowd": {"crowd_min": 3}}, "crowd_min"), ({"lead_shape": "zig"}, "lead_shape"),
                                      ({"restart_time": 0.0}, "restart_time"), ({"lead_retreat": -1.0}, "lead_retreat")])
def test_bad_lead_and_crowd_parameters_are_refused(kw, word):
    with pytest.raises(ValueError, match=word):
        make_planner("cbot", **kw)


@pytest.mark.parametrize("seed", range(4))
def test_compiled_grid_dijkstra_matches_scipy(seed):
    from stlplan.costtogo import _free_mask, grid_distances, grid_distances_scipy
    from stlplan.envs import make_env

    rng = np.random.default_rng(seed)
    free = rng.random((40 + 9 * seed, 35 + 5 * seed)) > 0.3  # random walls, unreachable pockets
    seeds = np.argwhere(free)[rng.choice(int(free.sum()), 3, replace=False)]
    d0 = rng.random(3) * 0.1
    a, b = grid_distances(free, 0.1, seeds, d0), grid_distances_scipy(free, 0.1, seeds, d0)
    assert np.array_equal(np.isinf(a), np.isinf(b)) and np.isinf(a).any()
    assert np.allclose(a[np.isfinite(a)], b[np.isfinite(b)], rtol=0, atol=1e-12)
    # a real map: the bugtrap's footprint-free grid
    sc = make_env("bugtrap", 1, seed=seed)
    r = sc.robots[0]
    g = 0.2 * np.arange(151)
    free = _free_mask(sc, r.shape, r.size, 0.01, 0.2, g, g)
    seeds = np.argwhere(free)[:1]
    a, b = grid_distances(free, 0.2, seeds, np.zeros(1)), grid_distances_scipy(free, 0.2, seeds, np.zeros(1))
    assert np.allclose(np.nan_to_num(a, posinf=-1), np.nan_to_num(b, posinf=-1), rtol=0, atol=1e-12)


def _kernel_calls():
    """One call of every kernel on fixed inputs: name -> outputs (arrays written in place included)."""
    from stlplan import kernels
    from stlplan.kernels import pack

    rng = np.random.default_rng(7)
    out = {}
    P = rng.uniform(0, 10, (40, 2))
    lo = rng.uniform(0, 9, (6, 2))
    out["static_clearance"] = kernels.static_clearance(P, lo, lo + 1.0, rng.uniform(0, 10, (3, 2)),
                                                       rng.uniform(0.2, 1, 3), True, 0.2, np.array([0, 0, 10, 10.0]), 5.0)
    g = np.full((3, 8), np.inf)
    kernels.grid_clearance(rng.uniform(0, 10, (3, 8, 2)), np.arange(8, dtype=np.int64), rng.uniform(0, 10, (4, 9, 2)),
                           rng.random((4, 9)) > 0.3, np.zeros(4), 2, 0.2, 0.3, g)
    out["grid_clearance"] = g
    X = kernels.rollout(np.array([[1.0, 1.0, 0.3, 0.2, 0.0]]), rng.uniform(-1, 1, (5, 2)), 20, 0.1, 0.0, 1.0, 0.7, 0.5, 2.0)
    out["rollout"] = X
    out["window_objective"] = kernels.window_objective(X, rng.uniform(-1, 1, (5, 2)), rng.uniform(0, 9, (11, 11)), 0.0,
                                                       0.0, 1.0, 11, 11, False, 8.0, 8.0, 0.5, 0.5, 0.5, 0.02, 2.0,
                                                       3.0, 3.0)
    Z = rng.uniform(-1, 1, (9, 2))
    Yn = rng.normal(size=(9, 2))
    mean, std = np.empty((30, 2)), np.empty((30, 2))
    th = np.tile(np.log([0.6, 0.6, 1.0, 1e-4]), (2, 1))
    assert kernels.fit_predict(Z, Yn, np.zeros(2), np.ones(2), rng.uniform(-1, 1, (30, 2)), th, mean, std)
    out["fit_predict"] = (mean, std)
    grad = np.empty(4)
    out["lml_grad"] = (kernels.lml_grad(Z, Yn[:, :1].copy(), th[0].copy(), grad), grad)
    best = np.empty(4)
    ev = kernels.optimize_theta(Z, Yn[:, :1].copy(), th[0].copy(), np.full(4, -5.0), np.full(4, 3.0), 3, 3, 11, best)
    out["optimize_theta"] = (ev, best)
    free = rng.random((30, 25)) > 0.1
    free[:21, :21] |= np.eye(21, dtype=bool)  # a diagonal from (0, 0) to (20, 20)
    out["grid_dijkstra"] = kernels.grid_dijkstra(free, 0.1, np.zeros(1, np.int64), np.zeros(1, np.int64), np.zeros(1))
    fp = pack(free)
    layers = np.empty((40, 30, 1), np.uint64)
    none = np.zeros((9, 1, 1), np.uint64)
    z2 = np.zeros((1, 1), np.int64)
    n = kernels.lead_sweep(fp, none, False, none, np.zeros(1, bool), z2, z2, z2, z2, np.zeros((1, 1), bool), False,
                           0, 0, 20, 20, 0, 39, 2, 0.25, 0.0, 0, layers)
    assert n > 20
    out["lead_sweep"] = (n, layers[:n])
    path = np.zeros((n, 2), np.int64)
    kernels.lead_shortest_walk(layers[:n].copy(), n, 25, 0, 0, 20, 20, none, False, path)
    out["lead_shortest_walk"] = path
    back = np.zeros((n, 2), np.int64)
    kernels.lead_walk_back(layers[:n].copy(), n, 20, 20, rng.uniform(0, 5, (30, 25)), 0.1, none, False, back)
    out["lead_walk_back"] = back
    return out


def test_every_kernel_is_exercised_by_the_backend_comparison():
    from stlplan import kernels

    assert set(_kernel_calls()) == set(kernels.KERNELS)


def test_just_in_time_kernels_equal_the_compiled_ones(tmp_path):
    """numba just in time (the fallback, from an empty cache, in a fresh process) computes exactly what the
    installed ahead-of-time module computes, for every kernel; both check their arguments."""
    import os
    import pickle
    import subprocess
    import sys

    from stlplan import kernels

    if kernels.backend() != "compiled":
        pytest.skip("no compiled kernels in this installation (the just-in-time path is the one in use)")
    code = ("import pickle, sys\n"
            "sys.path.insert(0, %r)\n"
            "from stlplan import kernels\n"
            "assert kernels.backend() == 'jit', kernels.backend()\n"
            "import test_cbot\n"
            "sys.stdout.buffer.write(pickle.dumps(test_cbot._kernel_calls()))\n") % os.path.dirname(__file__)
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "STLPLAN_KERNELS": "jit"}
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, timeout=600)
    assert out.returncode == 0, out.stderr.decode()
    jit = pickle.loads(out.stdout)
    aot = _kernel_calls()
    for name in kernels.KERNELS:
        a, b = aot[name], jit[name]
        for x, y in zip(a if isinstance(a, tuple) else (a,), b if isinstance(b, tuple) else (b,)):
            np.testing.assert_array_equal(np.asarray(x), np.asarray(y), err_msg=name)


def test_kernels_refuse_wrong_arrays():
    from stlplan import kernels

    P = np.zeros((4, 2))
    z = np.zeros((0, 2))
    ok = kernels.static_clearance(P, z, z, z, np.zeros(0), True, 0.2, np.array([0, 0, 4, 4.0]), 5.0)
    assert ok.shape == (4,)
    for bad in (P[:, :1], P.astype(np.float32), np.asfortranarray(np.zeros((3, 2))), P.tolist(), P[::2]):
        with pytest.raises(TypeError, match="static_clearance: argument 0"):
            kernels.static_clearance(bad, z, z, z, np.zeros(0), True, 0.2, np.array([0, 0, 4, 4.0]), 5.0)


def test_compiled_kernels_are_in_use_when_required():
    """The CI installs with STLPLAN_REQUIRE_COMPILED=1: there the ahead-of-time module must be the one in use
    (built from the current sources), and importing the kernels imports no numba."""
    import os
    import subprocess
    import sys

    if os.environ.get("STLPLAN_REQUIRE_COMPILED", "") in ("", "0"):
        pytest.skip("STLPLAN_REQUIRE_COMPILED is not set")
    code = ("import sys\nfrom stlplan import kernels\nkernels.load()\n"
            "assert kernels.backend() == 'compiled'\nassert 'numba' not in sys.modules\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                         env={k: v for k, v in os.environ.items() if k != "STLPLAN_KERNELS"})
    assert out.returncode == 0, out.stderr


@pytest.mark.parametrize("obstacles", [[], [{"type": "box", "center": [5, 5], "size": [2, 3]},
                                            {"type": "circle", "center": [2.5, 7], "radius": 0.8}]])
@pytest.mark.parametrize("with_lead", [False, True])
def test_window_objective_compiled_equals_numpy(obstacles, with_lead):
    """The compiled objective of window samples equals its numpy form (cost-to-go of the braking
    point by the grid field or the straight distance, heading, length, smoothness, lead)."""
    from stlplan.guide import SpaceTimeLead
    from stlplan.planners.cbot import CBOTParams, _Problem

    sc = _scenario(obstacles=obstacles)
    pb = _Problem(sc.robots[0], sc, ConstraintSet(), CBOTParams())
    assert pb.field.euclidean == (not obstacles)
    rng = np.random.default_rng(len(obstacles) + with_lead)
    if with_lead:
        pb.lead = SpaceTimeLead(np.array([0.0, 5.0, 9.0]), np.array([[1.0, 1.0], [4.0, 2.0], [8.0, 8.5]]), 9.0)
    for _ in range(20):
        S0 = np.r_[rng.uniform(0.5, 9.5, 2), rng.uniform(-np.pi, np.pi), rng.uniform(0, 1), rng.uniform(-0.5, 0.5)]
        X = rollout_commands(S0, rng.uniform([-0.2, -1], [1.2, 1], (12, 2)), 30, sc.dt, sc.robots[0].dynamics)
        Z = rng.uniform(-1, 1, (12, 2))
        t_end = rng.uniform(0, 12)
        a = pb.window_objective(X, Z, t_end)
        b = pb.window_objective_reference(X, Z, t_end)
        assert np.allclose(a, b, rtol=1e-12, atol=1e-12)
