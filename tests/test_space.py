"""The single-robot planning space (stlplan.planners.space) and robots that reverse (v_min < 0)."""

import math

import numpy as np
import pytest

from stlplan.constraints import ConstraintSet, MovingFootprint
from stlplan.planners import make_planner
from stlplan.planners.space import RobotSpace
from stlplan.scenario import scenario_from_dict
from stlplan.verify import verify

REVERSING = {"model": "unicycle", "v_min": -0.5, "v_max": 0.5, "a_max": 0.5, "omega_max": 0.02, "alpha_max": 0.5}


def _dead_end(n_robots=1):
    """A robot deep in a dead-end corridor, facing the dead end, its goal behind it: with omega_max 0.02 rad/s
    turning round takes 157 s, the horizon is 40 s: it must back out."""
    robots = [{"name": "backer", "start": [7.0, 2.0, 0.0], "goal": [2.0, 2.0], "size": 0.3, "dynamics": REVERSING}]
    if n_robots > 1:
        robots.append({"name": "other", "start": [1.0, 8.0, 0.0], "goal": [8.0, 8.0], "size": 0.3})
    return scenario_from_dict({
        "format": "stlplan.scenario/1", "name": "dead-end", "bounds": [0, 0, 10, 10], "horizon": 40,
        "goal_radius": 0.3, "epsilon": 0.05, "robots": robots,
        "obstacles": [{"type": "box", "center": [6.5, 3.05], "size": [5, 0.5]},
                      {"type": "box", "center": [6.5, 0.95], "size": [5, 0.5]},
                      {"type": "box", "center": [9.1, 2.0], "size": [0.2, 1.6]}]})


@pytest.mark.parametrize("planner, n", [("cbot", 1), ("rrt", 1), ("stlcbot", 2), ("kcbot", 2), ("ppcbot", 2),
                                        ("stlrrt", 2), ("pprrt", 2)])
def test_a_robot_backs_out_of_a_dead_end(planner, n):
    sc = _dead_end(n)
    res = make_planner(planner).solve(sc, seed=0, time_limit=30.0)
    assert res.status.value == "solved", res.message
    rep = verify(sc, res)
    assert rep.success, rep.problems
    tr = res.trajectory("backer")
    assert tr.v.min() < -0.2  # it reversed
    assert tr.v.min() >= REVERSING["v_min"] - 1e-9
    assert abs(tr.v[0]) <= 1e-9 and abs(tr.v[-1]) <= 0.05  # from rest to rest
    assert np.max(np.abs(np.diff(np.unwrap(tr.theta)))) < 0.01  # it never turned round


def test_stop_point_and_braking_when_reversing():
    sc = _dead_end()
    sp = RobotSpace(sc.robots[0], sc)
    fwd = np.array([5.0, 2.0, 0.0, 0.4, 0.0])
    back = np.array([5.0, 2.0, 0.0, -0.4, 0.0])
    d = 0.4 ** 2 / (2 * 0.5)
    assert sp.stop_point(fwd) == pytest.approx([5.0 + d, 2.0])
    assert sp.stop_point(back) == pytest.approx([5.0 - d, 2.0])  # behind it
    for S in (fwd, back):
        n = int(sp.brake_steps(S[None])[0])
        assert n == math.ceil(0.4 / (0.5 * sc.dt) - 1e-9)
        br = sp.brake_rollouts(S[None], n)[0]
        assert br[-1, 3] == 0.0 and br[-1, 4] == 0.0
        assert br[-1, 0] == pytest.approx(sp.stop_point(S)[0], abs=0.01)
        X = sp.brake(S)  # the sampled check's braking: at rest at its end
        assert X[-1, 3] == pytest.approx(0.0, abs=1e-12) and X[-1, 0] == pytest.approx(br[-1, 0], abs=1e-9)
    assert np.all(sp.start_state() == [7.0, 2.0, 0.0, 0.0, 0.0])


def test_sampled_and_certified_checks_agree_on_an_obvious_case():
    """A motion straight through a moving footprint fails both checks; one far from it passes both."""
    sc = _dead_end()
    c = MovingFootprint("x", np.array([0.0, 10.0]), np.array([[5.0, 4.0], [5.0, 9.0]]), "box", 0.3)  # at y = 6 at t = 4
    sp = RobotSpace(sc.robots[0], sc, ConstraintSet([c]))
    t = 3.5 + sc.dt * np.arange(11)
    through = np.zeros((1, 11, 5))
    through[0, :, 0] = np.linspace(4.0, 6.0, 11)
    through[0, :, 1] = 6.0
    far = through.copy()
    far[0, :, 1] = 8.5
    for X, clear in ((through, False), (far, True)):
        sampled = np.min(sp.sampled_constraint_clearance(X, t)) > sp.constraint_need
        P = X[0, :, :2]
        certified = bool(np.all(sp.segments_ok(P[:-1], P[1:], t[:-1], t[1:])))
        assert sampled == certified == clear
