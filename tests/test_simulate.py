"""Monte-Carlo execution under disturbance (stlplan.simulate, `stlplan simulate`, `solve --epsilon`)."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from stlplan.cli import main
from stlplan.errors import ParameterError
from stlplan.model import SingleIntegrator, Unicycle
from stlplan.planners import make_planner
from stlplan.result import Status, load_result
from stlplan.scenario import save_scenario, scenario_from_dict
from stlplan.simulate import (Disturbance, SimOptions, find_max_disturbance, simulate, wilson_interval)
from stlplan.verify import verify


def room(robots=2, **kw):
    """A 6 m x 4 m room; robot k goes 2 m east along y = 1 + k (boxes of half-width 0.15)."""
    doc = {"format": "stlplan.scenario/1", "name": "room", "bounds": [0, 0, 6, 4],
           "robots": [{"name": f"r{k}", "start": [1, 1 + k, 0], "goal": [3, 1 + k], "size": 0.15}
                      for k in range(robots)],
           "horizon": 30, "goal_radius": 0.2, **kw}
    return scenario_from_dict(doc)


@pytest.fixture(scope="module")
def plan():
    sc = room(2, obstacles=[{"type": "box", "center": [2.0, 3.3], "size": [0.4, 0.4]}])
    res = make_planner("stlcbot").solve(sc, seed=0, time_limit=30)
    assert res.status == Status.SOLVED and verify(sc, res).success
    return sc, res


@pytest.fixture(scope="module")
def integrator_plan():
    sc = room(2)
    sc = sc.with_robots([replace(sc.robots[0], dynamics=SingleIntegrator(0.8, "2")),
                         replace(sc.robots[1], dynamics=SingleIntegrator(0.8, "inf"))])
    res = make_planner("stlcbot").solve(sc, seed=0, time_limit=30)
    assert res.status == Status.SOLVED and verify(sc, res).success
    return sc, res


# --------------------------------------------------------------------------- tracking without disturbance
def test_zero_disturbance_reproduces_the_plan_and_keeps_the_margins(plan):
    sc, res = plan
    runs = simulate(sc, res, Disturbance.scaled(0.0), SimOptions(runs=3))
    ex = runs.execution
    assert ex.max_tracking_error.max() < 3e-3  # the chord between dt samples against the arc driven
    rep = verify(sc, res)
    assert abs(ex.pair_min[0] - rep.min_clearance["robots"]) < 3e-3
    assert all(r["success"] and r["margin_kept"] and r["all_reached"] and not r["collided"] for r in runs.records)
    assert abs(runs.records[0]["robustness"] - res.metrics["robustness"]) < 5e-3
    # one fine step per dt: the same RK4 steps as the plan's, so the plan comes back to rounding
    one = simulate(sc, res, Disturbance(), SimOptions(runs=1, substeps=1), robustness=False)
    assert one.execution.max_tracking_error.max() < 1e-9


def test_the_controller_corrects_errors_open_loop_does_not(plan):
    sc, res = plan
    d = Disturbance(speed=0.1, turn=0.1)
    fb = simulate(sc, res, d, SimOptions(runs=10), robustness=False).summary["max_tracking_error"]["p50"]
    ol = simulate(sc, res, d, SimOptions(runs=10, kx=0, ky=0, ktheta=0), robustness=False)
    assert fb < 0.5 * ol.summary["max_tracking_error"]["p50"]


# --------------------------------------------------------------------------- bounds
@pytest.mark.parametrize("v_min", [0.0, -0.4])
def test_the_executed_states_respect_all_five_bounds(v_min):
    sc = room(2)
    lim = Unicycle(v_min=v_min, v_max=0.8, a_max=0.4, omega_max=0.6, alpha_max=1.5)
    sc = sc.with_robots([replace(r, dynamics=lim) for r in sc.robots])
    res = make_planner("stlcbot").solve(sc, seed=1, time_limit=30)
    assert res.status == Status.SOLVED
    runs = simulate(sc, res, Disturbance.scaled(0.4), SimOptions(runs=6, record_states=True), robustness=False)
    S, h = runs.execution.states, runs.execution.h  # (B, R, steps + 1, 5)
    v, w = S[..., 3], S[..., 4]
    tol = 1e-9
    assert v.max() <= lim.v_max + tol and v.min() >= lim.v_min - tol
    assert np.abs(w).max() <= lim.omega_max + tol
    assert np.abs(np.diff(v, axis=2)).max() / h <= lim.a_max * (1 + 1e-9)
    assert np.abs(np.diff(w, axis=2)).max() / h <= lim.alpha_max * (1 + 1e-9)
    assert np.abs(np.diff(w, axis=2)).max() / h > 0.9 * lim.alpha_max  # the noise does push to the bounds
    if v_min < 0:
        assert v.min() < -0.05  # the robot that may reverse does
    # the states follow the unicycle (x' = v cos theta, y' = v sin theta) between fine steps
    x, y, th = S[..., 0], S[..., 1], S[..., 2]
    vm = 0.5 * (v[..., 1:] + v[..., :-1])
    thm = 0.5 * (th[..., 1:] + th[..., :-1])
    assert np.abs(np.diff(x, axis=2) - h * vm * np.cos(thm)).max() < 1e-4
    assert np.abs(np.diff(y, axis=2) - h * vm * np.sin(thm)).max() < 1e-4


def test_single_integrators_track_within_their_norm(integrator_plan):
    sc, res = integrator_plan
    zero = simulate(sc, res, Disturbance(), SimOptions(runs=2))
    assert zero.execution.max_tracking_error.max() < 1e-9  # proportional tracker with the exact feed-forward
    assert all(r["success"] for r in zero.records)
    runs = simulate(sc, res, Disturbance.scaled(0.3), SimOptions(runs=5, record_states=True), robustness=False)
    S, h = runs.execution.states, runs.execution.h
    step = np.diff(S[..., :2], axis=2) / h  # velocities (B, R, steps, 2)
    assert np.hypot(step[:, 0, :, 0], step[:, 0, :, 1]).max() <= 0.8 * (1 + 1e-9)  # 2-norm robot
    assert np.abs(step[:, 1]).max() <= 0.8 * (1 + 1e-9)  # inf-norm robot
    assert np.abs(step[:, 1]).max() > 0.79
    assert runs.summary["max_tracking_error"]["max"] > 0.05


# --------------------------------------------------------------------------- statistics
def test_wilson_interval_on_known_cases():
    z = 1.959963984540054
    for k, n in ((5, 10), (81, 263), (199, 200), (0, 200), (200, 200)):
        lo, hi = wilson_interval(k, n, 0.95)
        # the other textbook form: (k + z^2/2) / (n + z^2) -+ z / (n + z^2) sqrt(k (n - k) / n + z^2 / 4)
        c = (k + z * z / 2) / (n + z * z)
        half = z / (n + z * z) * math.sqrt(k * (n - k) / n + z * z / 4)
        assert (lo, hi) == pytest.approx((max(c - half, 0.0) if k else 0.0, min(c + half, 1.0) if k < n else 1.0),
                                         abs=1e-12)
    assert wilson_interval(0, 200)[1] == pytest.approx(z * z / (200 + z * z))  # the "rule of 3.84"
    # coverage: about 95 % of intervals hold the true p (Wilson's is close to nominal here)
    rng = np.random.default_rng(7)
    for p, n in ((0.9, 50), (0.5, 30), (0.98, 200)):
        ks = rng.binomial(n, p, 4000)
        cover = np.mean([lo <= p <= hi for lo, hi in (wilson_interval(int(k), n) for k in ks)])
        assert 0.92 <= cover <= 0.985, (p, n, cover)
    with pytest.raises(ParameterError, match="successes"):
        wilson_interval(3, 2)


# --------------------------------------------------------------------------- seeds, bisection
def test_seeds_are_reproducible(plan):
    sc, res = plan
    a = simulate(sc, res, Disturbance.scaled(0.1), SimOptions(runs=4, seed=3), robustness=False)
    b = simulate(sc, res, Disturbance.scaled(0.1), SimOptions(runs=4, seed=3), robustness=False)
    c = simulate(sc, res, Disturbance.scaled(0.1), SimOptions(runs=4, seed=4), robustness=False)
    assert a.records == b.records
    assert np.array_equal(a.execution.positions, b.execution.positions)
    assert not np.array_equal(a.execution.positions, c.execution.positions)
    # the jitter alone delays or advances each robot by at most its bound, on the fine grid
    j = simulate(sc, res, Disturbance(jitter=0.5), SimOptions(runs=8, seed=1), robustness=False).execution.jitter
    assert np.abs(j).max() <= 0.5 + 1e-12 and np.abs(j).max() > 0.2 and len(np.unique(j)) > 4


def test_bisection_brackets_the_largest_tolerated_bound(plan):
    sc, res = plan
    opt = SimOptions(runs=12)
    fm = find_max_disturbance(sc, res, opt, bracket=(0.0, 0.64), tol=0.04)
    assert not fm["at_least"] and not fm["fails_at_lo"]
    d = fm["max_disturbance"]
    probes = dict((round(x, 12), f) for x, f in fm["probes"])
    assert probes[round(d, 12)] >= 0.99 and probes[round(fm["first_failing"], 12)] < 0.99
    assert fm["first_failing"] - d <= 0.04 + 1e-9 and len(fm["probes"]) == 2 + 4
    # monotone in the target: asking for fewer collision-free runs tolerates at least as much
    loose = find_max_disturbance(sc, res, opt, target=0.5, bracket=(0.0, 0.64), tol=0.04)
    assert loose["max_disturbance"] >= d
    # and the collision-free fraction falls with the bound (common random numbers)
    fr = [simulate(sc, res, Disturbance.scaled(x), opt, robustness=False).summary["collision_free"]["p"]
          for x in (0.0, d, 2 * fm["first_failing"])]
    assert fr[0] == fr[1] == 1.0 and fr[2] < 0.99


# --------------------------------------------------------------------------- command line
def test_simulate_command_writes_the_runs_file(tmp_path, capsys, plan):
    sc, res = plan
    s, r, out = tmp_path / "s.json", tmp_path / "r.json", tmp_path / "runs.json"
    save_scenario(sc, s)
    from stlplan.result import save_result

    save_result(res, r)
    rc = main(["simulate", str(s), str(r), "--runs", "5", "--disturbance", "0.05", "--keep-trajectories", "2",
               "-o", str(out)])
    o, e = capsys.readouterr()
    assert rc == 0 and e == "" and o.startswith("simulated: room by stlcbot, 5 runs at disturbance 0.05 m")
    doc = json.loads(out.read_text())
    assert doc["format"] == "stlplan.simruns/1" and doc["result"] == str(r) and len(doc["scenario_sha256"]) == 64
    assert doc["options"]["disturbance"] == {"position": 0.05, "speed": 0.05, "turn": 0.05, "jitter": 0.05,
                                             "tau": 0.5}
    assert len(doc["runs"]) == 5 and doc["summary"]["success"]["n"] == 5
    tr = doc["runs"][0]["trajectories"]
    assert set(tr) == {"r0", "r1"} and set(tr["r0"]) == {"t", "x", "y"}
    assert tr["r0"]["t"][1] == pytest.approx(sc.dt) and len(tr["r0"]["x"]) == len(tr["r0"]["t"])
    assert "trajectories" in doc["runs"][1] and "trajectories" not in doc["runs"][2]
    # bad input: one line, exit 2, nothing written
    for argv, msg in ((["--runs", "0", "--disturbance", "0.1"], "runs: must be an integer >= 1"),
                      (["--disturbance", "-1"], "disturbance: must be a number >= 0"),
                      ([], "give --disturbance D"),
                      (["--disturbance", "0.1", "--param", "kq=1"], "--param kq: unknown")):
        bad = tmp_path / "bad.json"
        rc = main(["simulate", str(s), str(r), *argv, "-o", str(bad)])
        o, e = capsys.readouterr()
        assert rc == 2 and e.count("\n") == 1 and msg in e and not bad.exists(), (argv, e)


def test_solve_epsilon_is_planned_recorded_and_verified(tmp_path, capsys):
    sc = room(2)
    s = tmp_path / "s.json"
    save_scenario(sc, s)
    r = tmp_path / "r.json"
    rc = main(["solve", str(s), "-p", "stlcbot", "--epsilon", "0.3", "-o", str(r), "--verify"])
    assert rc == 0, capsys.readouterr()
    res = load_result(r)
    assert res.metrics["epsilon"] == 0.3 and sc.epsilon == 0.0
    capsys.readouterr()
    rc = main(["verify", str(s), str(r), "--json"])
    rep = json.loads(capsys.readouterr().out)
    assert rc == 0 and rep["epsilon"] == 0.0  # verify judges the scenario's problem, whatever was planned
    rc = main(["verify", str(s), str(r), "--json", "--epsilon", "0.3"])
    rep = json.loads(capsys.readouterr().out)
    assert rc == 0 and rep["epsilon"] == 0.3  # the planned margin, asked for
    assert rep["min_clearance"]["robots"] > 0.6 - 1e-6  # the plan keeps 2 epsilon between the robots
    # a margin the plan does not have fails the verifier
    assert main(["verify", str(s), str(r), "--epsilon", "0.8"]) == 1
    capsys.readouterr()
    # and the plan made with epsilon 0 would not pass with 0.3
    r0 = tmp_path / "r0.json"
    assert main(["solve", str(s), "-p", "stlcbot", "-o", str(r0)]) == 0
    assert load_result(r0).metrics["epsilon"] == 0.0
    capsys.readouterr()
    assert main(["solve", str(s), "-p", "stlcbot", "--epsilon", "-0.1", "-o", str(tmp_path / "x.json")]) == 2
    e = capsys.readouterr().err
    assert e.count("\n") == 1 and "epsilon: must be a number of metres >= 0" in e
    with pytest.raises(ParameterError, match="epsilon"):
        sc.with_epsilon(float("nan"))


def test_moving_obstacles_and_start_times_are_honoured():
    sc = room(2, dynamic_obstacles=[{"type": "circle", "radius": 0.2,
                                     "waypoints": [[0.0, [2.0, 3.8]], [8.0, [2.0, 0.2]]]}])
    sc = sc.with_robots([replace(sc.robots[0], start_time=3.0), sc.robots[1]])
    res = make_planner("stlcbot").solve(sc, seed=0, time_limit=30)
    rep = verify(sc, res)
    assert res.status == Status.SOLVED and rep.success
    runs = simulate(sc, res, Disturbance(), SimOptions(runs=2), robustness=False)
    ex = runs.execution
    want = min(rep.min_clearance["obstacles"], rep.min_clearance["moving"])
    assert abs(ex.obstacle_min[0] - want) < 3e-3  # the moving obstacle counts, as in the verifier
    early = ex.t < 3.0 - 1e-9
    assert np.abs(ex.positions[0, 0, early] - np.array(sc.robots[0].start[:2])).max() < 1e-9  # holds until 3 s
    # the same plan run 3 s early or late meets the obstacle (or the other robot) in some runs
    late = simulate(sc, res, Disturbance(jitter=3.0), SimOptions(runs=20), robustness=False)
    assert late.summary["collision_free"]["p"] < 1.0


def test_capped_clearance_equals_clearance_with_a_cap():
    from stlplan.envs import make_env
    from stlplan.geometry import World

    sc = make_env("forest", 2, 1)
    sc = replace(sc, obstacles=sc.obstacles + (scenario_from_dict({
        **json.loads(json.dumps({"format": "stlplan.scenario/1", "name": "p", "bounds": [0, 0, 30, 30],
                                 "robots": [{"name": "a", "start": [1, 1], "goal": [2, 2]}],
                                 "obstacles": [{"type": "polygon", "vertices": [[10, 10], [12, 10], [11, 13]]}]}))},
        semantic=False).obstacles[0],))
    w = World(sc)
    P = np.random.default_rng(0).uniform(-1, 31, (5000, 2))
    for shape in ("box", "disc"):
        for size, cap in ((0.2, 2.0), (0.0, 0.5), (0.3, 5.0)):
            assert np.array_equal(w.capped_clearance(P, shape, size, cap), w.clearance(P, shape, size, cap=cap))
