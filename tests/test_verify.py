"""The independent verifier on hand-made plans: a correct plan passes, each
subtly wrong variant fails the right check (and only that one where sensible).

Trajectories are integrated here with RK4 on fine sub-steps (piecewise
constant accelerations), not with ``stlplan.dynamics``.
"""

from __future__ import annotations

import copy
import json
import math
import time

import numpy as np
import pytest

from stlplan.result import Result, Status, Trajectory
from stlplan.scenario import scenario_from_dict
from stlplan.mission import mission_robustness
from stlplan.verify import Report, Tolerances, verify

# --------------------------------------------------------------------------- helpers


def integrate(start, controls, dt, sub=20):
    """Unicycle samples (t, x, y, theta, v, omega) for per-step (a, alpha), RK4 on ``sub`` sub-steps."""
    s = np.array([start[0], start[1], start[2], 0.0, 0.0])
    out = [np.r_[0.0, s]]
    h = dt / sub
    for k, (a, al) in enumerate(controls):
        def f(q):
            return np.array([q[3] * math.cos(q[2]), q[3] * math.sin(q[2]), q[4], a, al])

        for _ in range(sub):
            k1 = f(s)
            k2 = f(s + h / 2 * k1)
            k3 = f(s + h / 2 * k2)
            k4 = f(s + h * k3)
            s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(np.r_[(k + 1) * dt, s])
    return np.array(out)


def ramp(v0, v1, a, dt):
    d = v1 - v0
    n = int(math.floor(abs(d) / (a * dt) + 1e-9))
    acc = [math.copysign(a, d)] * n
    rest = d - sum(acc) * dt
    if abs(rest) > 1e-12:
        acc.append(rest / dt)
    return acc


def straight(D, vc, a, dt, wait=0):
    """Per-step (a, alpha): wait, speed up to vc, cruise, stop, covering about D metres."""
    up, down = ramp(0.0, vc, a, dt), ramp(vc, 0.0, a, dt)

    def dist(acc, v):
        s = 0.0
        for q in acc:
            s += v * dt + q * dt * dt / 2
            v += q * dt
        return s

    nc = max(0, round((D - dist(up, 0.0) - dist(down, vc)) / (vc * dt)))
    return [(0.0, 0.0)] * wait + [(q, 0.0) for q in up] + [(0.0, 0.0)] * nc + [(q, 0.0) for q in down]


def traj(name, arr, model="unicycle"):
    if model == "unicycle":
        return Trajectory(name, model, *[arr[:, i].copy() for i in range(6)])
    return Trajectory(name, model, arr[:, 0].copy(), arr[:, 1].copy(), arr[:, 2].copy())


def solved(*trajs, status=Status.SOLVED):
    return Result("test", "hand", status, list(trajs))


def problems_of(rep: Report, check: str) -> str:
    return "\n".join(p for p in rep.problems if p.startswith(check + ":"))


def assert_checks(rep: Report, **expected):
    """``expected``: check name -> bool; every other check must pass."""
    got = {"solved": rep.solved, "well_formed": rep.well_formed, "safe": rep.safe, "reached": rep.reached,
           "kinodynamic": rep.kinodynamic, "spec_ok": rep.spec_ok is not False}
    want = {k: True for k in got}
    want.update(expected)
    assert got == want, rep.problems
    assert rep.success == all(want.values())


# --------------------------------------------------------------------------- scenarios
DT = 0.1
BASE = {
    "format": "stlplan.scenario/1", "name": "two", "bounds": [-3, -3, 3, 3],
    "obstacles": [{"type": "box", "center": [0, 0], "size": [0.4, 0.4]}],
    "robots": [{"name": "r0", "start": [-2, -1, 0], "goal": [2, -1], "shape": "box", "size": 0.15},
               {"name": "r1", "start": [-2, 1, 0], "goal": [2, 1], "shape": "box", "size": 0.15}],
    "dt": DT, "horizon": 30, "goal_radius": 0.3, "epsilon": 0.05, "spec": None,
}
PROFILE = straight(4.0, 0.4, 0.4, DT)

# coarse time step: between-sample effects are large (steps of 0.5 m at cruise)
CDT = 0.5
CROSS = {
    "format": "stlplan.scenario/1", "name": "cross", "bounds": [-4, -4, 4, 4], "obstacles": [],
    "robots": [{"name": "r0", "start": [-2.75, 0, 0], "goal": [2.75, 0], "shape": "box", "size": 0.1},
               {"name": "r1", "start": [0, -2.75, math.pi / 2], "goal": [0, 2.75], "shape": "box", "size": 0.1}],
    "dt": CDT, "horizon": 20, "goal_radius": 0.3, "epsilon": 0.0, "spec": None,
}
CPROFILE = straight(5.5, 1.0, 0.5, CDT)


def scenario(base=BASE, **changes):
    d = copy.deepcopy(base)
    robots = changes.pop("robots", None)
    d.update(changes)
    if robots:
        for i, rc in robots.items():
            d["robots"][i].update(rc)
    return scenario_from_dict(d)


@pytest.fixture(scope="module")
def good():
    """The correct plan on BASE: two robots on parallel lanes."""
    a0 = integrate((-2, -1, 0), PROFILE, DT)
    a1 = integrate((-2, 1, 0), PROFILE, DT)
    return a0, a1


def cross_plan(wait1=6, shape0="box", shape1="box"):
    a0 = integrate((-2.75, 0, 0), CPROFILE, CDT)
    a1 = integrate((0, -2.75, math.pi / 2), straight(5.5, 1.0, 0.5, CDT, wait=wait1), CDT)
    return a0, a1


# --------------------------------------------------------------------------- the correct plans
def test_correct_plan_is_accepted(good):
    sc = scenario()
    rep = verify(sc, solved(traj("r0", good[0]), traj("r1", good[1])))
    assert_checks(rep)
    assert rep.problems == []
    assert rep.min_clearance["robots"] == pytest.approx(2.0 - 0.3)
    assert rep.min_clearance["obstacles"] == pytest.approx(1.0 - 0.2 - 0.15)
    assert rep.path_length["r0"] == pytest.approx(4.0, abs=0.05)
    assert 9.0 < rep.arrival_time["r0"] < 11.0
    assert mission_robustness(sc, [traj("r0", good[0]), traj("r1", good[1])]) > 0


def test_correct_crossing_plan_is_accepted():
    a0, a1 = cross_plan(wait1=6)
    rep = verify(scenario(CROSS), solved(traj("r0", a0), traj("r1", a1)))
    assert_checks(rep)


def test_report_to_dict_and_summary(good):
    rep = verify(scenario(), solved(traj("r0", good[0]), traj("r1", good[1])))
    d = json.loads(json.dumps(rep.to_dict()))
    assert d["success"] is True and d["failed_checks"] == [] and d["spec_ok"] is None
    lines = rep.summary_lines()
    assert [ln.split()[0] for ln in lines] == ["status", "trajectories", "safe", "reached", "kinodynamic",
                                               "spec", "success"]
    assert lines[2].startswith("safe         yes  (min robot clearance 1.700 m, min obstacle clearance 0.650 m")


# --------------------------------------------------------------------------- between samples
@pytest.mark.parametrize("shape0, shape1", [("box", "box"), ("disc", "disc"), ("box", "disc"), ("disc", "box")])
def test_robots_collide_only_between_samples(shape0, shape1):
    """(1) Crossing paths: clear at every sample, overlapping between two of them."""
    sc = scenario(CROSS, robots={0: {"shape": shape0}, 1: {"shape": shape1}})
    a0, a1 = cross_plan(wait1=0)
    P0, P1 = a0[:, 1:3], a1[:, 1:3]
    if shape0 == shape1 == "box":  # the samples themselves are clear
        assert np.min(np.max(np.abs(P0 - P1), axis=1)) > 0.2
    trajs = [traj("r0", a0), traj("r1", a1)]
    rep = verify(sc, solved(*trajs))
    assert_checks(rep, safe=False)
    assert "r0 and r1 collide between t=3.50 s and t=4.00 s" in problems_of(rep, "safe")
    assert rep.min_clearance["robots"] < 0
    # the sampled mission does not see it: that is why the verifier sweeps
    assert mission_robustness(sc, trajs) > 0


@pytest.mark.parametrize("shape", ["box", "disc"])
@pytest.mark.parametrize("obstacle", [
    {"type": "box", "center": [-1.5, 0.13], "size": [0.1, 0.1]},
    {"type": "polygon", "vertices": [[-1.55, 0.18], [-1.45, 0.18], [-1.5, 0.08]]},
    {"type": "circle", "center": [-1.5, 0.15], "radius": 0.07},
], ids=["box", "polygon", "circle"])
def test_obstacle_cut_between_samples(obstacle, shape):
    """(2) The footprint grazes an obstacle between two samples that are both clear of it."""
    sc = scenario(CROSS, obstacles=[obstacle], robots={0: {"shape": shape}})
    a0, a1 = cross_plan(wait1=6)
    rep = verify(sc, solved(traj("r0", a0), traj("r1", a1)))
    assert_checks(rep, safe=False)
    msg = problems_of(rep, "safe")
    assert "r0 hits obstacle 0" in msg and "between t=2.00 s and t=2.50 s" in msg
    assert rep.min_clearance["obstacles"] < 0
    # the same obstacle moved 3 cm away is missed
    far = copy.deepcopy(obstacle)
    for key in ("center",):
        if key in far:
            far[key][1] += 0.03
    if "vertices" in far:
        far["vertices"] = [[x, y + 0.03] for x, y in far["vertices"]]
    rep = verify(scenario(CROSS, obstacles=[far], robots={0: {"shape": shape}}), solved(traj("r0", a0), traj("r1", a1)))
    assert_checks(rep)
    assert 0 < rep.min_clearance["obstacles"] < 0.03 + 1e-9


# --------------------------------------------------------------------------- kinodynamic variants
def _with_r0(good, arr=None, model="unicycle"):
    return solved(traj("r0", good[0] if arr is None else arr, model), traj("r1", good[1]))


def _omega_profile():
    p = list(PROFILE)
    turn = [(0.0, 1.8)] * 4 + [(0.0, -1.8)] * 8 + [(0.0, 1.8)] * 4  # omega peaks at 0.72 > 0.6981
    return p[:40] + turn + p[56:]


def _accel_jump_profile():
    p = list(PROFILE)
    p[2], p[3] = (0.525, 0.0), (0.275, 0.0)  # dv/dt = 1.05 a_max on one step
    return p


VARIANTS = {
    # (3) speed limit broken by 2 %
    "speed": (lambda g: integrate((-2, -1, 0), straight(4.0, 1.02, 0.4, DT), DT), "speed v = 1.02"),
    # (4) acceleration jump
    "accel": (lambda g: integrate((-2, -1, 0), _accel_jump_profile(), DT), "acceleration |dv/dt| = 0.525"),
    # (5) omega limit broken
    "omega": (lambda g: integrate((-2, -1, 0), _omega_profile(), DT), "turn rate |omega| = 0.72"),
}


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_limit_violations(good, name):
    make, text = VARIANTS[name]
    rep = verify(scenario(), _with_r0(good, make(good)))
    assert_checks(rep, kinodynamic=False)
    assert text in problems_of(rep, "kinodynamic")
    assert "r0:" in problems_of(rep, "kinodynamic")


def test_limits_exactly_met_pass(good):
    """At v_max, a_max, omega_max exactly (and a hair above) the plan passes."""
    sc = scenario(robots={0: {"dynamics": {"model": "unicycle", "v_max": 0.4 * (1 - 1e-7), "a_max": 0.4,
                                           "omega_max": 0.72, "alpha_max": 1.8}}})
    rep = verify(sc, _with_r0(good, integrate((-2, -1, 0), _omega_profile(), DT)))
    assert_checks(rep)


def test_heading_not_following_omega(good):
    """(6) theta drifts by 0.02 rad per step more than omega says."""
    a = good[0].copy()
    a[:, 3] += 0.02 * np.arange(len(a))
    rep = verify(scenario(), _with_r0(good, a))
    assert_checks(rep, kinodynamic=False)
    assert "heading does not follow omega" in problems_of(rep, "kinodynamic")


def test_position_not_following_v_theta(good):
    """(7) the position jumps by 1 cm for ten steps."""
    a = good[0].copy()
    a[50:60, 1] += 0.01
    rep = verify(scenario(), _with_r0(good, a))
    assert_checks(rep, kinodynamic=False)
    msg = problems_of(rep, "kinodynamic")
    assert "position does not follow v and theta" in msg and "(2 steps)" in msg


def test_small_heading_residual_within_tolerance(good):
    """A rounding-size perturbation (1e-7) is not flagged."""
    a = good[0].copy()
    a[50:60, 3] += 1e-7
    a[50:60, 1] += 1e-7
    assert_checks(verify(scenario(), _with_r0(good, a)))


def test_vanishing_at_goal(good):
    """(8) the trajectory ends inside the goal region while still moving at 0.6 m/s."""
    a = integrate((-2, -1, 0), [(0.4, 0.0)] * 15 + [(0.0, 0.0)] * 100, DT)
    k = int(np.flatnonzero(a[:, 1] >= 1.9)[0])
    a = a[: k + 1]
    assert a[-1, 4] == pytest.approx(0.6)
    rep = verify(scenario(), _with_r0(good, a))
    assert_checks(rep, kinodynamic=False)
    assert "r0 is not at rest at its last sample" in problems_of(rep, "kinodynamic")


def test_single_integrator_trajectory_for_unicycle(good):
    """(11)"""
    rep = verify(scenario(), _with_r0(good, model="single_integrator"))
    assert_checks(rep, kinodynamic=False)
    assert "r0 is a unicycle robot but its trajectory is a single_integrator one" in problems_of(rep, "kinodynamic")


def test_wrong_start_and_early_move(good):
    sc = scenario(robots={1: {"start_time": 2.0}})
    rep = verify(sc, _with_r0(good))
    assert_checks(rep, kinodynamic=False)
    assert "r1 moves before its start_time 2 s" in problems_of(rep, "kinodynamic")
    a1 = integrate((-2, 1, 0), straight(4.0, 0.4, 0.4, DT, wait=20), DT)
    assert_checks(verify(sc, solved(traj("r0", good[0]), traj("r1", a1))))
    a = good[0].copy()
    a[:, 1] += 0.01
    rep = verify(scenario(), _with_r0(good, a))
    assert_checks(rep, kinodynamic=False)
    assert "r0 starts at (-1.99, -1)" in problems_of(rep, "kinodynamic")


def test_start_heading_modulo_two_pi(good):
    a = good[0].copy()
    a[:, 3] += 2 * math.pi
    assert_checks(verify(scenario(), _with_r0(good, a)))
    a[:, 3] += 0.01
    rep = verify(scenario(), _with_r0(good, a))
    assert "heading" in problems_of(rep, "kinodynamic")


def test_single_integrator_robot_speed(good):
    dyn = {"model": "single_integrator", "v_max": 0.4, "norm": "2"}
    sc = scenario(robots={0: {"dynamics": dyn}})
    assert_checks(verify(sc, _with_r0(good, model="single_integrator")))
    dyn = {"model": "single_integrator", "v_max": 0.39, "norm": "inf"}
    rep = verify(scenario(robots={0: {"dynamics": dyn}}), _with_r0(good, model="single_integrator"))
    assert_checks(rep, kinodynamic=False)
    assert "> v_max = 0.39" in problems_of(rep, "kinodynamic")


# --------------------------------------------------------------------------- structure, goals, bounds
def test_missing_robot(good):
    """(9)"""
    rep = verify(scenario(), solved(traj("r0", good[0])))
    assert_checks(rep, well_formed=False, reached=False)
    assert "no trajectory for robot r1" in problems_of(rep, "trajectories")


@pytest.mark.parametrize("kind, text", [
    ("duplicate", "a second trajectory for r1"),
    ("unknown", "is for 'r9', which is not a robot of the scenario"),
    ("not_increasing", "t is not strictly increasing"),
    ("late_start", "t starts at 0.05 s, not 0"),
])
def test_malformed_trajectory_sets(good, kind, text):
    trs = [traj("r0", good[0]), traj("r1", good[1])]
    if kind == "duplicate":
        trs.append(traj("r1", good[1]))
    elif kind == "unknown":
        trs.append(traj("r9", good[1]))
    elif kind == "not_increasing":
        trs[1].t[5] = trs[1].t[4]
    else:
        trs[1].t = trs[1].t + 0.05
    rep = verify(scenario(), solved(*trs))
    assert not rep.well_formed and not rep.success
    assert text in problems_of(rep, "trajectories")


def test_status_not_solved(good):
    rep = verify(scenario(), solved(traj("r0", good[0]), traj("r1", good[1]), status=Status.TIMEOUT))
    assert_checks(rep, solved=False)
    assert "result status is 'timeout'" in problems_of(rep, "status")
    rep = verify(scenario(), Result("two", "hand", Status.FAILED, []))
    assert not (rep.success or rep.safe or rep.reached or rep.kinodynamic or rep.well_formed)


def test_goal_not_reached_by_horizon(good):
    """(10) arrival at about 9.8 s, horizon 8 s; and a plan that stops 1 m short."""
    rep = verify(scenario(horizon=8.0), _with_r0(good))
    assert not rep.reached and rep.arrival_time["r0"] is None
    assert "r0 is never within goal_radius 0.3 m of its goal by the horizon 8 s" in problems_of(rep, "reached")
    assert rep.safe and rep.kinodynamic and rep.well_formed
    short = integrate((-2, -1, 0), straight(3.0, 0.4, 0.4, DT), DT)
    rep = verify(scenario(), _with_r0(good, short))
    assert_checks(rep, reached=False)
    assert "r0's last sample" in problems_of(rep, "reached")


def test_leaves_the_goal_again(good):
    """Inside the goal region at some time, but the last sample is outside."""
    a = integrate((-2, -1, 0), straight(4.6, 0.4, 0.4, DT), DT)
    rep = verify(scenario(), _with_r0(good, a))
    assert_checks(rep, reached=False)
    assert rep.arrival_time["r0"] is not None
    assert "r0's last sample" in problems_of(rep, "reached")


def test_leaves_the_bounds(good):
    """(12) a swerve takes the footprint within 1 cm of the lower wall (epsilon is 5 cm).

    Bounds and footprints are convex and motion is linear between samples,
    so a footprint inside the bounds at two samples is inside in between:
    the samples decide exactly.
    """
    sc = scenario(bounds=[-3, -1.21, 3, 3])
    assert_checks(verify(sc, _with_r0(good)))
    p = list(PROFILE)
    swerve = [(0.0, -1.0)] * 3 + [(0.0, 1.0)] * 3 + [(0.0, 0.0)] * 20 + [(0.0, 1.0)] * 3 + [(0.0, -1.0)] * 3
    a = integrate((-2, -1, 0), p[:20] + swerve + p[52:], DT)
    assert a[:, 2].min() < -1.21 + 0.15 + 0.05
    rep = verify(sc, _with_r0(good, a))
    assert_checks(rep, safe=False)
    assert "r0 leaves the bounds" in problems_of(rep, "safe")


def test_dt_step_too_large(good):
    """(14) one sample of the cruise removed: a step of 0.2 s > dt."""
    a = np.delete(good[1], 50, axis=0)
    rep = verify(scenario(), solved(traj("r0", good[0]), traj("r1", a)))
    assert_checks(rep, well_formed=False)
    assert "r1: step of 0.2 s > dt = 0.1 s" in problems_of(rep, "trajectories")


# --------------------------------------------------------------------------- moving obstacles, spec
@pytest.mark.parametrize("t0, hit", [(4.0, True), (10.0, False)])
def test_moving_obstacle(good, t0, hit):
    """(13) a disc crossing r0's lane while r0 is there (t0 = 4), or after it passed (t0 = 10)."""
    dyn = [{"type": "circle", "radius": 0.1, "waypoints": [[t0, [0.0, -2.5]], [t0 + 3.0, [0.0, 0.5]]]}]
    rep = verify(scenario(dynamic_obstacles=dyn), _with_r0(good))
    if hit:
        assert_checks(rep, safe=False)
        assert "r0 is hit by moving obstacle 0 (circle)" in problems_of(rep, "safe")
        assert rep.min_clearance["moving"] < 0
    else:
        assert_checks(rep)
        assert rep.min_clearance["moving"] > 0.05


@pytest.mark.parametrize("spec, ok", [
    ("F[0,5] (x(r0) >= 100)", False),   # (15)
    ("F[0,30] (x(r0) >= 1.5) & G[0,30] (dist_inf(r0, r1) > 1)", True),
])
def test_spec(good, spec, ok):
    rep = verify(scenario(spec=spec), _with_r0(good))
    assert rep.spec_ok is ok
    if ok:
        assert_checks(rep)
        assert rep.spec_robustness > 0
    else:
        assert_checks(rep, spec_ok=False)
        assert rep.spec_robustness == pytest.approx(-100.2)  # x(r0) = -0.2 at t = 5
        assert "is violated (robustness -100.2" in problems_of(rep, "spec")


# --------------------------------------------------------------------------- exact geometry edge cases
def _si_scenario(d, shapes=("box", "box"), eps=0.0):
    doc = {
        "format": "stlplan.scenario/1", "name": "touch", "bounds": [-5, -5, 5, 5], "obstacles": [],
        "robots": [{"name": "a", "start": [0, 0], "goal": [0, 0], "shape": shapes[0], "size": 0.2,
                    "dynamics": {"model": "single_integrator", "v_max": 1.0}},
                   {"name": "b", "start": [d, 0], "goal": [d, 0], "shape": shapes[1], "size": 0.3,
                    "dynamics": {"model": "single_integrator", "v_max": 1.0}}],
        "dt": 0.1, "horizon": 10, "goal_radius": 0.1, "epsilon": eps,
    }
    return scenario_from_dict(doc, semantic=False)


@pytest.mark.parametrize("shapes", [("box", "box"), ("disc", "disc"), ("box", "disc"), ("disc", "box")])
@pytest.mark.parametrize("eps", [0.0, 0.05])
def test_touching_counts_as_collision(shapes, eps):
    """Footprints exactly 2 epsilon apart collide; 1 nm more is safe."""
    d = 0.2 + 0.3 + 2 * eps
    for dd, safe in ((d, False), (d + 1e-9, True)):
        sc = _si_scenario(dd, shapes, eps)
        trs = [Trajectory("a", "single_integrator", [0.0, 0.1], [0.0, 0.0], [0.0, 0.0]),
               Trajectory("b", "single_integrator", [0.0], [dd], [0.0])]
        rep = verify(sc, solved(*trs))
        assert rep.safe is safe, (dd, rep.problems)


def test_tolerances_are_configurable(good):
    a = good[0].copy()
    a[50:60, 1] += 0.01
    rep = verify(scenario(), _with_r0(good, a), tol=Tolerances(residual_abs=0.02))
    assert rep.kinodynamic


# --------------------------------------------------------------------------- scale
def _team(n_robots=50, n_samples=1000, crossing=False):
    """Robots on parallel lanes 1 m apart (and, with ``crossing``, half of them on columns)."""
    T = (n_samples - 1) * DT
    robots, trajs = [], []
    t = np.arange(n_samples) * DT
    # speed profile: 0.5 m/s^2 up to 0.4 m/s, cruise, down to 0, then rest
    v = np.minimum(np.minimum(0.4, 0.4 * t), np.maximum(0.0, 0.4 * (T - 5.0 - t)))
    s = np.r_[0.0, np.cumsum(0.5 * DT * (v[1:] + v[:-1]))]
    for i in range(n_robots):
        col = crossing and i % 2 == 1
        lane = -25.0 + i
        x0, y0, th = ((lane, -23.0, math.pi / 2) if col else (-22.0, lane, 0.0))
        x, y = x0 + s * math.cos(th), y0 + s * math.sin(th)
        robots.append({"name": f"r{i}", "start": [x0, y0, th], "goal": [float(x[-1]), float(y[-1])],
                       "shape": "box", "size": 0.2})
        trajs.append(Trajectory(f"r{i}", "unicycle", t, x, y, np.full(n_samples, th), v, np.zeros(n_samples)))
    obstacles = [{"type": "box", "center": [-23.5 + 2 * k, 27.0], "size": [0.5, 0.5]} for k in range(20)]
    doc = {"format": "stlplan.scenario/1", "name": "team", "bounds": [-30, -30, 30, 30], "obstacles": obstacles,
           "robots": robots, "dt": DT, "horizon": T + 1, "goal_radius": 0.3, "epsilon": 0.02}
    return scenario_from_dict(doc, semantic=False), trajs


def test_fifty_robots_thousand_samples_is_fast():
    sc, trajs = _team()
    t0 = time.perf_counter()
    rep = verify(sc, solved(*trajs))
    elapsed = time.perf_counter() - t0
    assert_checks(rep)
    assert rep.min_clearance["robots"] == pytest.approx(1.0 - 0.4)
    assert elapsed < 5.0
    sc, trajs = _team(crossing=True)
    t0 = time.perf_counter()
    rep = verify(sc, solved(*trajs))
    elapsed = time.perf_counter() - t0
    assert not rep.safe and rep.kinodynamic and rep.reached
    assert elapsed < 5.0


# --------------------------------------------------------------------------- exact minima vs dense sampling
STATIC_SHAPES = [{"type": "box", "center": [0.2, -0.1], "size": [0.6, 0.4]},
                 {"type": "circle", "center": [0.1, 0.2], "radius": 0.4},
                 {"type": "polygon", "vertices": [[-0.5, -0.2], [0.5, 0.0], [0.2, 0.9], [-0.1, 0.2]]}]
MOVING_SHAPES = [{"type": "circle", "radius": 0.3, "waypoints": [[0, [1.5, -1.0]], [4, [-1.5, 0.5]]]},
                 {"type": "box", "size": [0.3, 0.5], "waypoints": [[0.7, [-1.5, 1.2]], [4.5, [1.5, -0.5]]]},
                 {"type": "polygon", "vertices": [[0, 0], [0.6, 0.1], [0.1, 0.5]],
                  "waypoints": [[0, [0.2, -2.0]], [5, [-0.2, 1.5]]]}]


def _random_walk(rng, n):
    P = rng.uniform(-1.5, 1.5, size=2) + np.cumsum(rng.normal(scale=0.4, size=(n, 2)), axis=0)
    return np.clip(P, -2.4, 2.4)


def _one_robot_doc(shape, size, P, obstacles=(), moving=()):
    return {"format": "stlplan.scenario/1", "name": "dense", "bounds": [-3, -3, 3, 3],
            "obstacles": list(obstacles), "dynamic_obstacles": list(moving),
            "robots": [{"name": "r0", "start": P[0].tolist(), "goal": P[-1].tolist(), "shape": shape, "size": size,
                        "dynamics": {"model": "single_integrator", "v_max": 10.0}}],
            "dt": 0.5, "horizon": 5, "goal_radius": 10.0, "epsilon": 0.0}


def _dense_times(T):
    return np.linspace(0.0, T, int(T / 0.5) * 500 + 1)


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("shape, size", [("box", 0.15), ("disc", 0.12)])
@pytest.mark.parametrize("kind, k", [("static", 0), ("static", 1), ("static", 2),
                                     ("moving", 0), ("moving", 1), ("moving", 2)])
def test_exact_obstacle_minima_match_dense_sampling(seed, shape, size, kind, k):
    """The reported minimum clearance (continuous time) is just below a 500-per-step sampling's."""
    from stlplan.geometry import World

    rng = np.random.default_rng(100 * seed + 7 * k + (kind == "moving"))
    P = _random_walk(rng, int(rng.integers(5, 11)))
    obs = [STATIC_SHAPES[k]] if kind == "static" else []
    mov = [MOVING_SHAPES[k]] if kind == "moving" else []
    sc = scenario_from_dict(_one_robot_doc(shape, size, P, obs, mov), semantic=False)
    tr = Trajectory("r0", "single_integrator", np.arange(len(P)) * 0.5, P[:, 0], P[:, 1])
    rep = verify(sc, solved(tr))
    world = World(sc)
    tt = _dense_times(max(tr.t[-1], sc.horizon))
    Q = tr.position_at(tt)
    if kind == "static":
        dense = min(world.static_clearance(Q, shape, size).min(), world.bounds_clearance(Q, shape, size).min())
        exact = rep.min_clearance["obstacles"]
    else:
        dense = world.dynamic_clearance(Q, tt, shape, size).min()
        exact = rep.min_clearance["moving"]
    if dense > -size:  # exact down to minus the robot size
        assert dense - 2e-3 <= exact <= dense + 1e-9
    assert rep.safe == (exact > 0)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("shapes", [("box", "box"), ("disc", "disc"), ("box", "disc")])
def test_exact_robot_minima_match_dense_sampling(seed, shapes):
    from stlplan.geometry import pair_clearance

    rng = np.random.default_rng(seed)
    sizes = (0.15, 0.1)
    Ps = [_random_walk(rng, int(rng.integers(4, 11))) for _ in range(2)]
    doc = _one_robot_doc(shapes[0], sizes[0], Ps[0])
    doc["robots"].append(dict(doc["robots"][0], name="r1", start=Ps[1][0].tolist(), goal=Ps[1][-1].tolist(),
                              shape=shapes[1], size=sizes[1]))
    sc = scenario_from_dict(doc, semantic=False)
    trs = [Trajectory(f"r{i}", "single_integrator", np.arange(len(P)) * 0.5, P[:, 0], P[:, 1])
           for i, P in enumerate(Ps)]
    rep = verify(sc, solved(*trs))
    tt = _dense_times(max(tr.t[-1] for tr in trs))
    dense = pair_clearance(trs[0].position_at(tt), trs[1].position_at(tt), shapes[0], sizes[0], shapes[1],
                           sizes[1]).min()
    exact = rep.min_clearance["robots"]
    assert dense - 2e-3 <= exact <= dense + 1e-9
    assert (exact > 0) == (not any("collide" in p for p in rep.problems))


# --------------------------------------------------------------------------- robots that reverse (v_min < 0)
def _reversing_scenario():
    rev = {"model": "unicycle", "v_min": -0.5, "v_max": 0.5, "a_max": 0.4, "omega_max": 0.6981, "alpha_max": 2.0472}
    return scenario(robots={0: {"start": [2, -1, math.pi], "dynamics": rev}})


def test_a_robot_that_reverses_to_its_goal_is_accepted(good):
    """r0 faces away from its goal (+x) and backs all the way there: negative speeds within v_min pass."""
    back = [(-a, al) for a, al in PROFILE]
    a0 = integrate((-2, -1, math.pi), back, DT)  # facing -x at x = -2, reversing toward +x to the goal
    sc = _reversing_scenario()
    sc = scenario(robots={0: {"start": [-2, -1, math.pi], "dynamics": sc.robots[0].dynamics.to_dict()}})
    assert a0[:, 4].min() < -0.3 and a0[-1, 1] == pytest.approx(2.0, abs=0.05)
    rep = verify(sc, solved(traj("r0", a0), traj("r1", good[1])))
    assert_checks(rep)


def test_reversing_beyond_v_min_or_ending_in_reverse_is_refused(good):
    sc = scenario(robots={0: {"start": [-2, -1, math.pi], "dynamics": {"model": "unicycle", "v_min": -0.2,
                                                                        "v_max": 0.5, "a_max": 0.4}}})
    a0 = integrate((-2, -1, math.pi), [(-a, al) for a, al in PROFILE], DT)  # reverses at 0.4 m/s > |v_min|
    rep = verify(sc, solved(traj("r0", a0), traj("r1", good[1])))
    assert_checks(rep, kinodynamic=False)
    assert "< v_min = -0.2 m/s" in problems_of(rep, "kinodynamic")
    # still reversing at 0.4 m/s when the trajectory ends (inside the goal region): not at rest
    sc = _reversing_scenario()
    sc = scenario(robots={0: {"start": [-2, -1, math.pi], "dynamics": sc.robots[0].dynamics.to_dict()}})
    a0 = integrate((-2, -1, math.pi), [(-0.4, 0.0)] * 10 + [(0.0, 0.0)] * 100, DT)
    k = int(np.flatnonzero(a0[:, 1] >= 1.9)[0])
    rep = verify(sc, solved(traj("r0", a0[: k + 1]), traj("r1", good[1])))
    assert_checks(rep, kinodynamic=False)
    assert "r0 is not at rest at its last sample" in problems_of(rep, "kinodynamic")
