"""Joint cBOT (composite state): members avoid each other, own constraints and obstacles; K-CBS uses it."""

import math

import numpy as np
import pytest

from stlplan.conflicts import detect_conflicts
from stlplan.constraints import ConstraintSet, MovingFootprint
from stlplan.planners import make_planner
from stlplan.planners import Deadline
from stlplan.planners.cbot_group import plan_joint
from stlplan.result import Result, Status, Trajectory
from stlplan.scenario import scenario_from_dict
from stlplan.verify import verify


def _swap(**kw):
    doc = {"format": "stlplan.scenario/1", "name": "swap", "bounds": [0, 0, 10, 4],
           "robots": [{"name": "a", "start": [1, 2, 0], "goal": [9, 2], "size": 0.2},
                      {"name": "b", "start": [9, 2, math.pi], "goal": [1, 2], "size": 0.2}],
           "horizon": 60, "goal_radius": 0.3, "epsilon": 0.05}
    doc.update(kw)
    return scenario_from_dict(doc)


def _verified(sc, members, out):
    sub = sc.with_robots([sc.robots[q] for q in members])
    res = Result(sub.name, "joint", Status.SOLVED,
                 [Trajectory.from_states(sc.robots[q].name, out[q].t, out[q].states) for q in members])
    return verify(sub, res)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_head_on_swap_is_planned_jointly(seed):
    sc = _swap()
    group = plan_joint(sc, [0, 1], [ConstraintSet(), ConstraintSet()], seed=seed, deadline=Deadline(20.0))
    assert group and group.status == Status.SOLVED, group.message
    out = group.plans
    rep = _verified(sc, [0, 1], out)
    assert rep.success, rep.summary_lines()
    assert not detect_conflicts(sc, [out[0], out[1]], mode="stl")


def test_members_meet_their_own_constraints_and_start_times():
    # member a must keep off a third robot's footprint parked in the middle until t = 6 s
    sc = _swap(robots=[{"name": "a", "start": [1, 2, 0], "goal": [9, 2], "size": 0.2},
                       {"name": "b", "start": [9, 2, math.pi], "goal": [1, 2], "size": 0.2, "start_time": 3.0}])
    c = MovingFootprint("x", np.zeros(1), np.array([[5.0, 2.0]]), "box", 0.3, 0.0, 6.0, 0.1)
    group = plan_joint(sc, [0, 1], [ConstraintSet([c]), ConstraintSet()], seed=0, deadline=Deadline(20.0))
    assert group, group.message
    out = group.plans
    a, b = out[0], out[1]
    f = np.linspace(0, 1, 5)
    P = (a.xy[:-1, None] * (1 - f[None, :, None]) + a.xy[1:, None] * f[None, :, None]).reshape(-1, 2)
    tt = (a.t[:-1, None] * (1 - f[None]) + a.t[1:, None] * f[None]).reshape(-1)
    assert ConstraintSet([c]).clearance(P, tt, "box", 0.2).min() > 0
    assert np.allclose(b.xy[b.t <= 3.0], [9.0, 2.0])  # b holds its start until start_time
    assert _verified(sc, [0, 1], out).success


def test_kcbs_merges_into_a_composite_meta_robot():
    sc = _swap()
    res = make_planner("stlcbot", merge_bound=0).solve(sc, seed=0, time_limit=30.0)
    assert res.status == Status.SOLVED, res.message
    assert res.stats["merges"] >= 1 and res.stats["joint_calls"] >= 1
    assert verify(sc, res).success
    # with the joint search off the fallback (prioritized coupled planning) is used
    res = make_planner("stlcbot", merge_bound=0, joint_max=0).solve(sc, seed=0, time_limit=30.0)
    assert res.status == Status.SOLVED and "joint_calls" not in res.stats
    assert verify(sc, res).success


def test_a_joint_search_out_of_time_says_so():
    sc = _swap()
    group = plan_joint(sc, [0, 1], [ConstraintSet(), ConstraintSet()], seed=0, deadline=Deadline.never().sub(0.0))
    assert not group and group.status == Status.TIMEOUT and group.plans == {}


def test_the_low_level_plans_jointly_through_its_interface():
    """K-CBS asks the low level whether it plans groups jointly instead of checking its class."""
    cbot, rrt = make_planner("cbot"), make_planner("rrt")
    assert cbot.plans_jointly and not rrt.plans_jointly
    sc = _swap()
    group = cbot.plan_joint(sc, [0, 1], [ConstraintSet(), ConstraintSet()], seed=0, deadline=Deadline(20.0))
    assert group and _verified(sc, [0, 1], group.plans).success
    with pytest.raises(NotImplementedError):
        rrt.plan_joint(sc, [0, 1], [ConstraintSet(), ConstraintSet()], seed=0, deadline=Deadline(5.0))
