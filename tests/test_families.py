"""The tight-coordination families (stlplan.families through stlplan.envs.make_env)."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from stlplan.envs import ALL_ENV_NAMES, make_env, same_component
from stlplan.errors import ParameterError
from stlplan.families import FAMILY_NAMES, FAMILY_SIZES, inversions, sequential_check
from stlplan.geometry import World, pair_clearance
from stlplan.model import BoxObstacle, Robot, Scenario
from stlplan.scenario import check_semantics, scenario_to_dict

SMALL = [("alcove", 2, 0), ("alcove", 4, 3), ("corridor-swap", 4, 1), ("corridor-swap", 8, 2), ("dense", 4, 0),
         ("dense", 8, 5), ("crossing", 4, 0), ("crossing", 12, 7)]


@pytest.fixture(scope="module")
def made():
    return {c: make_env(*c[:2], seed=c[2]) for c in SMALL}


def test_registered_after_the_four_maps():
    assert ALL_ENV_NAMES[4:] == FAMILY_NAMES
    assert set(FAMILY_SIZES) == set(FAMILY_NAMES)


@pytest.mark.parametrize("case", [("alcove", 3, 4), ("corridor-swap", 4, 0), ("dense", 4, 2), ("crossing", 8, 1)])
def test_deterministic_per_seed(case):
    a, b = make_env(*case[:2], seed=case[2]), make_env(*case[:2], seed=case[2])
    assert json.dumps(scenario_to_dict(a), default=float) == json.dumps(scenario_to_dict(b), default=float)
    c = make_env(case[0], case[1], seed=case[2] + 1)
    assert [r.start for r in c.robots] != [r.start for r in a.robots] or c.obstacles != a.obstacles


@pytest.mark.parametrize("case", SMALL)
def test_valid_reachable_and_sequentially_solvable(made, case):
    sc = made[case]
    check_semantics(sc)
    assert sc.n_robots == case[1] and sc.meta["env"] == case[0]
    w = World(sc)
    for r in sc.robots:
        for p in (r.start_xy, r.goal_xy):
            assert w.clearance(p[None], r.shape, r.size)[0] > sc.epsilon
        assert same_component(sc, r.start_xy, r.goal_xy, r.shape, r.size, h=0.05)
        assert math.isfinite(sc.meta["lower_bounds"][r.name])
    for what in ("start_xy", "goal_xy"):
        for i, a in enumerate(sc.robots):
            for b in sc.robots[i + 1:]:
                assert pair_clearance(getattr(a, what)[None], getattr(b, what)[None], a.shape, a.size, b.shape,
                                      b.size)[0] > 2 * sc.epsilon
    if sc.meta["solvable"]["argument"] == "sequential":
        order = [sc.robot_index(n) for n in sc.meta["solvable"]["order"]]
        seq = sequential_check(sc, 0.05, order=order)
        assert seq is not None
        assert sc.horizon >= sum(d / r.v_max for r, d in zip(sc.robots, seq[1]))


def test_the_sequential_check_sees_a_blocked_corridor():
    # a 0.8 m corridor: robot b rests in it (later in the order), a must pass it
    wall = (BoxObstacle((5.0, 1.4), (10.0, 1.2)),)
    a = Robot("a", (0.5, 0.4, 0.0), (9.5, 0.4))
    b = Robot("b", (5.0, 0.4, 0.0), (9.0, 1.4 + 0.0))
    sc = Scenario("t", (0.0, 0.0, 10.0, 2.0), (a, replace(b, goal=(5.0, 0.4))), wall, epsilon=0.05)
    assert sequential_check(sc, 0.05, order=[0, 1]) is None
    assert sequential_check(sc, 0.05) is None  # in no order: b never leaves the tube
    sc2 = replace(sc, robots=(a, replace(b, start=(8.0, 0.4, 0.0), goal=(2.0, 0.4))))
    assert sequential_check(sc2, 0.05) is None  # head-on in a corridor with no room: unsolvable one by one
    sc3 = replace(sc, robots=(a, replace(b, start=(9.5, 0.4, 0.0), goal=(9.5, 0.4))))  # b never moves...
    assert sequential_check(sc3, 0.05) is None  # ...and sits on a's goal


def test_alcove_tube_is_one_robot_wide_and_the_order_changes(made):
    for (fam, n, seed), sc in made.items():
        if fam != "alcove":
            continue
        o = sc.meta["options"]
        one = 2 * o["size"] + 2 * o["epsilon"]
        assert one < sc.meta["map"]["width"] < 2 * one  # two robots cannot be abreast in the tube
        xs = np.argsort([r.start[0] for r in sc.robots])
        goal_rank = np.argsort(np.argsort([sc.robots[i].goal[0] for i in xs]))
        assert inversions(goal_rank) >= 1 and inversions(goal_rank) == sc.meta["solvable"]["inversions"]
        # a robot in a pocket clears a robot passing in the tube below it
        x0, y0, x1, y1 = sc.meta["map"]["pockets"][0]
        P = np.array([[0.5 * (x0 + x1), y1 - o["size"] - o["epsilon"] - 0.01]])
        Q = np.array([[0.5 * (x0 + x1), o["size"] + o["epsilon"] + 0.01]])
        w = World(sc)
        assert w.clearance(P, "box", o["size"])[0] > sc.epsilon and w.clearance(Q, "box", o["size"])[0] > sc.epsilon
        assert pair_clearance(P, Q, "box", o["size"], "box", o["size"])[0] > 2 * sc.epsilon
    sc = make_env("alcove", 4, seed=0, order="reverse")
    assert sc.meta["solvable"]["inversions"] == 6


def test_corridor_swap_groups_swap_ends(made):
    sc = made[("corridor-swap", 8, 2)]
    west, east = sc.meta["map"]["rooms"]
    c = sc.meta["map"]["corridor"]
    o = sc.meta["options"]
    one = 2 * o["size"] + 2 * o["epsilon"]
    assert one < c[3] - c[1] < 2 * one
    assert all(p[3] - p[1] >= 2 * one for p in sc.meta["map"]["passing_places"])
    inside = lambda p, R: R[0] <= p[0] <= R[2] and R[1] <= p[1] <= R[3]  # noqa: E731
    for r in sc.robots[:4]:
        assert inside(r.start, west) and inside(r.goal, east)
    for r in sc.robots[4:]:
        assert inside(r.start, east) and inside(r.goal, west)


def test_dense_world_robots_and_dead_ends(made):
    sc = made[("dense", 8, 5)]
    assert sc.bounds == (0.0, 0.0, 10.0, 10.0)
    assert 0.08 <= sc.meta["map"]["density"] <= 0.13
    assert all(r.shape == "disc" and 0.3 <= r.size <= 0.5 for r in sc.robots)
    w = World(sc)
    for k in range(2):  # the dead-end robots may reverse; straight ahead is the dead end's back wall
        r = sc.robots[k]
        assert r.dynamics.v_min < 0
        head = np.array([math.cos(r.start[2]), math.sin(r.start[2])])
        assert w.clearance((r.start_xy + 0.3 * head)[None], "disc", r.size)[0] < 0
        assert w.clearance((r.start_xy - 1.0 * head)[None], "disc", r.size)[0] > sc.epsilon
    assert all(r.dynamics.v_min == 0 for r in sc.robots[2:])


def test_crossing_streams_cross_the_junction(made):
    sc = made[("crossing", 12, 7)]
    x0, y0, x1, y1 = sc.meta["map"]["junction"]
    kw, ks = sc.meta["map"]["streams"]
    assert kw + ks == 12
    for r in sc.robots[:kw]:
        assert r.start[0] < x0 and r.goal[0] > x1 and y0 < r.start[1] < y1
    for r in sc.robots[kw:]:
        assert r.start[1] < y0 and r.goal[1] > y1 and x0 < r.start[0] < x1


@pytest.mark.parametrize("opt, match", [({"width": 1.2}, "width"), ({"pockets": 0}, "pockets"),
                                        ({"v_min": 0.5}, "v_min"), ({"order": "up"}, "order"),
                                        ({"bogus": 1}, "bogus"), ({"density": -0.1}, "density")])
def test_bad_options_name_the_field(opt, match):
    with pytest.raises(ParameterError, match=match):
        make_env("alcove", 2, seed=0, **opt)


def test_cli_makes_a_family(tmp_path):
    from stlplan.cli import main

    out = tmp_path / "a.json"
    assert main(["scenario", "make", "--env", "alcove", "--robots", "3", "--seed", "2", "--option", "pockets=2",
                 "-o", str(out)]) == 0
    assert json.loads(out.read_text())["meta"]["env"] == "alcove"
