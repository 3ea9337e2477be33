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
