"""The CasADi smoothing stage (issue 18): shorter and smoother plans that still verify, single-integrator
corners made unicycle turns, passing orders kept, and the input returned whenever the stage cannot do
better."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import make_scenario

from stlplan.errors import ParameterError
from stlplan.mission import mission_robustness
from stlplan.planners import make_planner
from stlplan.result import Result, Status, Trajectory
from stlplan.smooth import SmoothOptions, smooth
from stlplan.verify import verify

BOX = [{"type": "box", "center": [5, 5], "size": [2, 2]}]


def _alpha_integral(tr: Trajectory) -> float:
    h = np.diff(tr.t)
    return float(((np.diff(tr.omega) / h) ** 2 * h).sum())


@pytest.fixture(scope="module")
def jagged():
    """An RRT plan around a box: valid, but with slack in length and a wiggly turn rate."""
    sc = make_scenario(obstacles=BOX)
    res = make_planner("rrt").solve(sc, seed=1, time_limit=20)
    assert verify(sc, res).success
    return sc, res


def test_jagged_plan_becomes_shorter_smoother_and_still_verified(jagged):
    sc, res = jagged
    out = smooth(sc, res)
    rep = verify(sc, out)
    assert rep.success, rep.problems
    assert not out.stats["smooth"]["kept_input"], out.message
    tin, tout = res.trajectories[0], out.trajectories[0]
    assert tout.model == "unicycle"
    assert tout.path_length() < 0.95 * tin.path_length()
    assert _alpha_integral(tout) < 0.5 * _alpha_integral(tin)
    assert tout.duration <= tin.duration + 1e-9
    assert np.all(np.diff(tout.t) <= sc.dt + 1e-9)
    assert mission_robustness(sc, out.trajectories) >= mission_robustness(sc, res.trajectories) - 1e-3
    assert out.planner == "rrt+smooth"
    assert out.params["smooth"]["mode"] == "length"
    g = out.stats["smooth"]["groups"][0]
    assert g["ipopt_status"] == "Solve_Succeeded" and g["iterations"] > 0 and g["time_s"] > 0
    assert out.metrics["path_length_total"] == pytest.approx(tout.path_length())


def test_robustness_mode_widens_the_margin_within_the_length_budget(jagged):
    sc, res = jagged
    out = smooth(sc, res, {"mode": "robustness"})
    assert verify(sc, out).success
    assert out.stats["smooth"]["robustness_after"] >= 2.0 * out.stats["smooth"]["robustness_before"]
    assert out.trajectories[0].path_length() <= 1.05 * res.trajectories[0].path_length() + 1e-9


def test_single_integrator_corner_becomes_a_feasible_unicycle_turn():
    # an L-shaped corridor: along y = 1, a right-angle corner at (9, 1), up x = 9
    sc = make_scenario(start=(1.0, 1.0, 0.0), goal=(9.0, 9.0),
                       obstacles=[{"type": "box", "center": [4, 6], "size": [8, 8]}])
    P = np.r_[np.c_[np.linspace(1, 9, 81), np.ones(81)], np.c_[np.full(80, 9.0), np.linspace(1.1, 9, 80)]]
    t = np.arange(len(P)) * sc.dt
    res = Result(sc.name, "polyline", Status.SOLVED, [Trajectory("a", "single_integrator", t, P[:, 0], P[:, 1])])
    assert not verify(sc, res).kinodynamic  # a unicycle cannot follow the corner
    out = smooth(sc, res)
    rep = verify(sc, out)
    assert rep.success, rep.problems
    tr = out.trajectories[0]
    assert tr.model == "unicycle"
    u = sc.robots[0].dynamics
    assert np.all(np.abs(tr.omega) <= u.omega_max * (1 + 1e-6))
    assert np.all(np.abs(np.diff(tr.v) / np.diff(tr.t)) <= u.a_max * (1 + 1e-6))
    assert tr.path_length() < res.trajectories[0].path_length()  # the corner is cut


def _crossing_times(res: Result) -> tuple[float, float]:
    a, b = res.trajectory("a"), res.trajectory("b")
    return float(np.interp(5.0, a.x, a.t)), float(np.interp(5.0, b.y, b.t))


def test_a_crossing_pair_keeps_its_passing_order(crossing):
    sc, res = crossing
    ta, tb = _crossing_times(res)
    out = smooth(sc, res)
    rep = verify(sc, out)
    assert rep.success, rep.problems
    assert not out.stats["smooth"]["kept_input"], out.message
    assert len(out.stats["smooth"]["groups"]) == 1  # the pair is smoothed jointly
    assert out.stats["smooth"]["groups"][0]["rows"]["pairs"] > 0
    sa, sb = _crossing_times(out)
    assert (sa < sb) == (ta < tb)
    assert rep.min_clearance["robots"] > 2 * sc.epsilon


@pytest.fixture(scope="module")
def crossing():
    robots = [{"name": "a", "start": [1, 5, 0], "goal": [9, 5], "size": 0.2},
              {"name": "b", "start": [5, 1, 1.5708], "goal": [5, 9], "size": 0.2}]
    sc = make_scenario(robots=robots)
    res = make_planner("stlcbot").solve(sc, seed=0, time_limit=30)
    assert verify(sc, res).success
    return sc, res


def test_a_split_pair_keeps_its_side_of_the_input_line_and_its_order(crossing):
    # joint_max=1: one program per robot, each on its side of the input's separating lines (decision 026)
    sc, res = crossing
    ta, tb = _crossing_times(res)
    out = smooth(sc, res, {"joint_max": 1, "workers": 1})
    rep = verify(sc, out)
    assert rep.success, rep.problems
    assert not out.stats["smooth"]["kept_input"], out.message
    gs = out.stats["smooth"]["groups"]
    assert [g["robots"] for g in gs] == [["a"], ["b"]] and all(g["rows"]["pairs"] > 0 for g in gs)
    assert {g["group"] for g in gs} == {0}  # one interaction group, two programs
    sa, sb = _crossing_times(out)
    assert (sa < sb) == (ta < tb)
    assert rep.min_clearance["robots"] > 2 * sc.epsilon


def test_a_failed_program_of_a_split_group_keeps_only_its_robot(crossing, monkeypatch):
    """Each split program keeps its robot on its side of the input's lines, which the input keeps too:
    when one robot's program fails, that robot keeps its input and the other is still smoothed."""
    from stlplan.smooth import stage

    sc, res = crossing
    calls = []
    real = stage.solve_group

    def second_fails(pb, **kw):
        calls.append(pb)
        w, st = real(pb, **kw)
        return (None, {**st, "ipopt_status": "Infeasible_Problem_Detected"}) if len(calls) == 2 else (w, st)

    monkeypatch.setattr(stage, "solve_group", second_fails)
    out = smooth(sc, res, {"joint_max": 1, "workers": 1})
    assert len(calls) == 2
    rep = verify(sc, out)
    assert rep.success, rep.problems
    assert not out.stats["smooth"]["kept_input"], out.message
    acc = {g["robots"][0]: g["accepted"] for g in out.stats["smooth"]["groups"]}
    assert acc == {"a": True, "b": False}
    np.testing.assert_array_equal(out.trajectories[1].x, res.trajectories[1].x)  # b: its input
    assert out.trajectories[0].path_length() < res.trajectories[0].path_length()
    assert "smoothed 1 of 2 robots" in out.message and "Infeasible" in out.message


def test_the_process_pool_gives_the_serial_result(crossing):
    sc, res = crossing
    ser = smooth(sc, res, {"joint_max": 1, "workers": 1})
    par = smooth(sc, res, {"joint_max": 1, "workers": 2})
    assert ser.stats["smooth"]["workers"] == 1 and par.stats["smooth"]["workers"] == 2
    assert verify(sc, par).success
    for a, b in zip(ser.trajectories, par.trajectories):
        np.testing.assert_allclose(a.x, b.x, atol=1e-9)
        np.testing.assert_allclose(a.y, b.y, atol=1e-9)
        np.testing.assert_allclose(a.t, b.t, atol=1e-9)


def test_a_second_pass_is_kept_only_when_shorter(jagged):
    sc, res = jagged
    one = smooth(sc, res)
    two = smooth(sc, res, {"passes": 2})
    assert verify(sc, two).success
    assert "passes" in two.stats["smooth"]
    l1, l2 = one.trajectories[0].path_length(), two.trajectories[0].path_length()
    assert l2 <= l1 + 1e-9
    assert (l2 < l1 - 1e-6) == ("pass_accepted" in two.stats["smooth"])


def test_far_apart_robots_are_smoothed_separately():
    robots = [{"name": "a", "start": [1, 1, 0], "goal": [9, 1], "size": 0.2},
              {"name": "b", "start": [1, 9, 0], "goal": [9, 9], "size": 0.2}]
    sc = make_scenario(robots=robots)
    res = make_planner("ppcbot").solve(sc, seed=0, time_limit=30)
    out = smooth(sc, res)
    assert verify(sc, out).success
    assert [g["robots"] for g in out.stats["smooth"]["groups"]] == [["a"], ["b"]]


def test_a_forced_ipopt_failure_returns_the_input_unchanged(jagged):
    sc, res = jagged
    out = smooth(sc, res, SmoothOptions(max_iter=1))
    assert out.stats["smooth"]["kept_input"]
    assert "input kept" in out.message and "IPOPT" in out.message
    assert out.stats["smooth"]["groups"][0]["ipopt_status"] == "Maximum_Iterations_Exceeded"
    assert out.planner == "rrt+smooth" and out.status == Status.SOLVED
    for a, b in zip(res.trajectories, out.trajectories):
        np.testing.assert_array_equal(a.x, b.x)
        np.testing.assert_array_equal(a.t, b.t)
    assert verify(sc, out).success


def test_an_exhausted_time_limit_returns_the_input(jagged):
    sc, res = jagged
    out = smooth(sc, res, {"time_limit": 0.01})
    assert out.stats["smooth"]["kept_input"] and "input kept" in out.message
    assert out.stats["smooth"]["groups"][0]["ipopt_status"].startswith("Maximum_WallTime_Exceeded")
    assert verify(sc, out).success


def test_moving_obstacle_start_time_circle_and_polygon_are_honoured():
    robots = [{"name": "a", "start": [1, 1, 0], "goal": [9, 9], "size": 0.2, "shape": "disc", "start_time": 2.0}]
    sc = make_scenario(robots=robots,
                       obstacles=[{"type": "circle", "center": [5, 5], "radius": 1.0},
                                  {"type": "polygon", "vertices": [[6, 1], [8, 1], [7, 3]]}],
                       dynamic_obstacles=[{"type": "circle", "radius": 0.4,
                                           "waypoints": [[0, [2, 8]], [20, [8, 2]]]}])
    res = make_planner("rrt").solve(sc, seed=2, time_limit=20)
    assert verify(sc, res).success
    out = smooth(sc, res)
    rep = verify(sc, out)
    assert rep.success, rep.problems
    assert not out.stats["smooth"]["kept_input"], out.message
    rows = out.stats["smooth"]["groups"][0]["rows"]
    assert rows["static"] > 0 and rows["moving"] > 0
    tr = out.trajectories[0]
    assert np.allclose(tr.position_at(np.linspace(0, 2.0, 5)), [1.0, 1.0])


def test_the_spec_parts_are_kept_with_their_robustness():
    from stlplan.mission import spec_robustness

    sc = make_scenario(spec="G[0,60](!in_box(a, 4, 4, 6, 6)) & F[0,40](dist_point(a, 2, 8) < 0.5)")
    res = make_planner("rrt").solve(sc, seed=0, time_limit=20)
    assert verify(sc, res).success
    out = smooth(sc, res)
    assert verify(sc, out).success
    assert not out.stats["smooth"]["kept_input"], out.message
    assert out.stats["smooth"]["groups"][0]["rows"]["spec_avoid"] > 0
    assert spec_robustness(sc, out.trajectories) >= spec_robustness(sc, res.trajectories) - 1e-3
    assert out.trajectories[0].path_length() < res.trajectories[0].path_length()


def test_an_unsolved_input_is_passed_through():
    sc = make_scenario()
    res = Result(sc.name, "rrt", Status.FAILED, [], message="no plan")
    out = smooth(sc, res)
    assert out.status == Status.FAILED and "nothing to smooth" in out.message
    assert out.planner == "rrt+smooth"


@pytest.mark.parametrize("opts, match", [
    ({"mode": "fast"}, "mode"),
    ({"w_length": -1}, "w_length"),
    ({"max_iter": 0}, "max_iter"),
    ({"joint_max": 0}, "joint_max"),
    ({"passes": 0}, "passes"),
    ({"nope": 1}, "unknown option 'nope'"),
    ({"trust": 2.0, "group_distance": 1.0}, "group_distance"),
])
def test_bad_options_are_refused_by_name(opts, match):
    with pytest.raises(ParameterError, match=match):
        SmoothOptions.from_dict(opts)


def test_wrong_argument_types_are_refused():
    sc = make_scenario()
    with pytest.raises(ParameterError, match="result"):
        smooth(sc, "r.json")
    with pytest.raises(ParameterError, match="options"):
        smooth(sc, Result(sc.name, "x", Status.FAILED), options=3)


# --------------------------------------------------------------------------- planner names and the CLI
def test_name_plus_smooth_is_a_planner():
    from stlplan.planners import make_planner as mk

    sc = make_scenario(obstacles=BOX)
    p = mk("rrt+smooth", **{"smooth.mode": "robustness", "smooth.max_iter": 200})
    assert p.name == "rrt+smooth" and p.options.mode == "robustness" and "smooth.mode" in p.explicit
    res = p.solve(sc, seed=1, time_limit=20)
    assert res.planner == "rrt+smooth" and verify(sc, res).success
    with pytest.raises(ParameterError, match="unknown option"):
        mk("rrt+smooth", **{"smooth.nope": 1})


def test_cli_smooth_and_solve_smooth(tmp_path, capsys):
    import json

    from stlplan.cli import main
    from stlplan.result import load_result, save_result
    from stlplan.scenario import save_scenario

    sc = make_scenario(obstacles=BOX)
    s, r, o = tmp_path / "s.json", tmp_path / "r.json", tmp_path / "o.json"
    save_scenario(sc, s)
    save_result(make_planner("rrt").solve(sc, seed=1, time_limit=20), r)
    assert main(["smooth", str(s), str(r), "-o", str(o), "-q"]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("smoothed: t by rrt+smooth") and "verified" in line
    assert load_result(o).planner == "rrt+smooth"
    assert main(["smooth", str(s), str(r), "-o", str(o), "--param", "max_iter=1"]) == 0
    assert capsys.readouterr().out.startswith("input kept:")
    assert main(["smooth", str(s), str(r), "-o", str(o), "--param", "nope=1"]) == 2
    assert "unknown option 'nope'" in capsys.readouterr().err
    assert main(["solve", str(s), "-p", "rrt", "--smooth", "-o", str(o), "-q"]) == 0
    doc = json.loads(o.read_text())
    assert doc["planner"] == "rrt+smooth" and "smooth" in doc["params"]


def test_circle_rows_hold_on_a_warm_start_that_passes_a_tree_with_its_flat_side():
    """A box robot passing a circle closer than its circumscribed disc allows (but clear in the
    verifier's inf-norm): the steps there get the grown circle's support half-planes, so the warm
    start satisfies every row (the circumscribed-disc rows alone made such programs infeasible)."""
    import math

    from stlplan.mission import mission_robustness
    from stlplan.model import CircleObstacle
    from stlplan.smooth.rows import RowBuilder

    sc = make_scenario(start=[1, 5, 0], goal=[9, 5], obstacles=[{"type": "circle", "center": [5, 5.8],
                                                                 "radius": 0.45}])
    res = make_planner("cbot").solve(sc, seed=0, time_limit=20)
    assert verify(sc, res).success
    P = res.trajectories[0].xy
    ob = sc.obstacles[0]
    assert isinstance(ob, CircleObstacle)
    floor = max(mission_robustness(sc, res.trajectories), 0.0)
    w = sc.robots[0].size + sc.epsilon + floor
    assert np.hypot(*(P - ob.center).T).min() < ob.radius + math.sqrt(2.0) * w  # the case arises
    rows = RowBuilder(None, trust=0.5)
    rows.static_circle(0, ob, P, "box", w, sc.dt)
    assert rows.A_rows and rows.C_rows
    for _, k, nx, ny, lam, b, _ in rows.A_rows:
        q = (1 - lam) * P[int(k)] + lam * P[int(k) + 1]
        assert nx * q[0] + ny * q[1] >= b - 1e-9
        # no more than the verifier asks along n: the circle grown by the square of half-width w
        assert b == pytest.approx(nx * ob.center[0] + ny * ob.center[1] + ob.radius + w * (abs(nx) + abs(ny)))
    for _, k, cx, cy, Rn, _, lam in rows.C_rows:
        q = (1 - lam) * P[int(k)] + lam * P[int(k) + 1]
        assert math.hypot(q[0] - cx, q[1] - cy) >= Rn - 1e-9
