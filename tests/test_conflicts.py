"""Tests of stlplan.conflicts: hand cases, the three detectors agree, between-samples checks."""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from stlplan.conflicts import (Conflict, common_grid, detect_conflicts, pair_robustness, pair_safety_formula,
                               segment_min_clearance, select_conflict, stl_pair_conflicts)
from stlplan.errors import ParameterError
from stlplan.geometry import pair_clearance
from stlplan.scenario import Robot, Scenario
from stlplan.stl import Monitor

METHODS = ("hash", "naive", "monitor")


def _sc(robots, dt=0.1, eps=0.0):
    return Scenario("t", (-50, -50, 50, 50), tuple(robots), dt=dt, horizon=100.0, epsilon=eps)


def _box(name, size=0.2, shape="box"):
    return Robot(name, (0.0, 0.0, 0.0), (1.0, 1.0), shape=shape, size=size)


def _line(p0, p1, t1, dt=0.1):
    """Constant-speed straight trajectory from p0 at 0 to p1 at t1, sampled every dt."""
    n = int(round(t1 / dt))
    t = dt * np.arange(n + 1)
    f = (t / t1)[:, None]
    return t, (1 - f) * np.asarray(p0, float) + f * np.asarray(p1, float)


def _all(sc, trajs, **kw):
    out = {m: detect_conflicts(sc, trajs, method=m, **kw) for m in METHODS}
    assert out["hash"] == out["naive"] == out["monitor"]
    return out["hash"]


# --------------------------------------------------------------------------- hand cases
def test_head_on_pair():
    # boxes of half-width 0.2, eps 0.05: d_min = 0.5; |dx| = |4 - 2t| < 0.5 for t in (1.75, 2.25)
    sc = _sc([_box("a"), _box("b")], eps=0.05)
    trajs = [_line((-2, 0), (2, 0), 4.0), _line((2, 0), (-2, 0), 4.0)]
    for mode in ("stl", "intersect"):
        (c,) = _all(sc, trajs, mode=mode)
        assert (c.i, c.j) == (0, 1)
        assert c.t_s == pytest.approx(1.8) and c.t_e == pytest.approx(2.2)
        assert c.robustness == pytest.approx(-0.5)
    # the samples alone give the same interval here
    (c,) = _all(sc, trajs, between=False)
    assert (c.t_s, c.t_e) == pytest.approx((1.8, 2.2))


def test_parked_robot_is_an_obstacle_after_its_end():
    # b arrives at the origin at t = 0.5 and stays; a crosses the origin at t = 3
    sc = _sc([_box("a", 0.2), _box("b", 0.15)])
    trajs = [_line((-3, 0), (3, 0), 6.0), _line((0, -0.5), (0, 0), 0.5)]
    (c,) = _all(sc, trajs)
    assert c.t_s == pytest.approx(2.7) and c.t_e == pytest.approx(3.3)  # |x| < 0.35 for t in (2.65, 3.35)
    assert c.robustness == pytest.approx(-0.35)
    assert c.t_s > trajs[1][0][-1]


def test_touching_exactly():
    # half-widths 0.25, centers 0.5 apart, eps 0: mu = 0 exactly at every sample
    sc = _sc([_box("a", 0.25), _box("b", 0.25)])
    t = 0.1 * np.arange(11)
    trajs = [(t, np.zeros((11, 2))), (t, np.tile([0.5, 0.0], (11, 1)))]
    mu = pair_robustness(trajs[0][1], trajs[1][1], sc.robots[0], sc.robots[1], 0.0)
    assert np.all(mu == 0.0)
    assert _all(sc, trajs, mode="stl") == []  # STL: mu = 0 satisfies the predicate
    (c,) = _all(sc, trajs, mode="intersect")  # closed footprints touch: K-CBS conflict
    assert (c.t_s, c.t_e, c.robustness) == (0.0, pytest.approx(1.0), 0.0)


def test_crossing_between_samples_is_found():
    # a jumps across b within one step: both samples clear, the segment goes through b
    sc = _sc([_box("a", 0.1), _box("b", 0.1)])
    t = np.array([0.0, 0.1, 0.2])
    trajs = [(t, np.array([[-0.6, 0.0], [0.6, 0.0], [0.6, 0.0]])), (t, np.zeros((3, 2)))]
    assert _all(sc, trajs, between=False) == []
    (c,) = _all(sc, trajs)
    assert (c.t_s, c.t_e) == pytest.approx((0.0, 0.1))
    assert c.robustness == pytest.approx(-0.2)


def test_corner_cut_between_samples():
    # relative motion (0.25, -0.05) -> (-0.05, 0.25) cuts the square of half-width 0.2
    sc = _sc([_box("a", 0.1), _box("b", 0.1)])
    t = np.array([0.0, 0.1])
    b = np.zeros((2, 2))
    a = np.array([[0.25, -0.05], [-0.05, 0.25]])
    (c,) = _all(sc, [(t, a), (t, b)])
    assert c.robustness == pytest.approx(0.1 - 0.2)  # closest point (0.1, 0.1)
    a_miss = np.array([[0.25, 0.5], [0.5, 0.25]])
    assert _all(sc, [(t, a_miss), (t, b)]) == []


@pytest.mark.parametrize("shapes", [("disc", "disc"), ("box", "disc"), ("disc", "box")])
def test_disc_pairs_use_pair_clearance(shapes):
    sc = _sc([_box("a", 0.2, shapes[0]), _box("b", 0.3, shapes[1])], eps=0.05)
    trajs = [_line((-2, 0.1), (2, 0.1), 4.0), _line((2, -0.1), (-2, -0.1), 4.0)]
    t, P = common_grid(trajs, 0.1)
    mu = (-0.1) + pair_clearance(P[0], P[1], shapes[0], 0.2, shapes[1], 0.3)
    (c,) = _all(sc, trajs, between=False)
    bad = np.flatnonzero(mu < 0)
    assert (c.t_s, c.t_e) == pytest.approx((t[bad[0]], t[bad[-1]]))
    assert c.robustness == mu.min()


def test_pair_formula_is_the_papers_monitor():
    ra, rb = _box("a", 0.2), _box("b", 0.3)
    f, sigs = pair_safety_formula(ra, rb, 0.05, 10.0)
    assert [str(s) for s in sigs] == ["t()", "x(a)", "y(a)", "x(b)", "y(b)"]
    mon = Monitor(f, sigs, dt=0.1)
    mon.add_sample([0.0, 0.0, 0.0, 1.0, 0.2])  # ||d||_inf = 1.0 > 0.6
    mon.add_sample([0.1, 0.0, 0.0, 0.4, 0.5])  # 0.5 < 0.6
    assert mon.pointwise() == pytest.approx([0.4, -0.1])
    assert mon.violations(pointwise=True) == [(1, 1)]


def test_select_conflict_orders():
    cs = [Conflict(0, 1, 1.0, 2.0, -0.1), Conflict(1, 2, 3.0, 4.0, -0.4), Conflict(0, 2, 0.5, 0.6, -0.01),
          Conflict(2, 3, 3.0, 3.5, -0.4)]
    assert select_conflict(cs, "stl") == cs[1]  # most negative, ties earliest then lowest pair
    assert select_conflict(cs, "intersect") == cs[2]  # earliest
    assert select_conflict([], "stl") is None


def test_grid_holds_last_sample_and_adds_off_grid_knots():
    t, P = common_grid([(np.array([0.0, 0.1, 0.25]), np.array([[0, 0], [1, 0], [2, 0.0]])),
                        (np.array([0.0]), np.array([[5.0, 5.0]]))], 0.1)
    assert t == pytest.approx([0.0, 0.1, 0.2, 0.25, 0.3])
    assert P[0, :, 0] == pytest.approx([0, 1, 1 + 2 / 3, 2, 2])
    assert np.all(P[1] == 5.0)


def test_robot_filters():
    sc = _sc([_box("a"), _box("b"), _box("c")])
    trajs = [_line((-2, 0), (2, 0), 4.0), _line((2, 0), (-2, 0), 4.0), _line((0, -2), (0, 2), 4.0)]
    full = _all(sc, trajs)
    assert {c.pair for c in full} == {(0, 1), (0, 2), (1, 2)}
    inv = detect_conflicts(sc, trajs, involving=[2])
    assert inv == [c for c in full if 2 in c.pair]
    assert detect_conflicts(sc, trajs, robots=[0, 1]) == [c for c in full if c.pair == (0, 1)]
    assert stl_pair_conflicts(sc, trajs, 1, 0) == [c for c in full if c.pair == (0, 1)]


# --------------------------------------------------------------------------- the paths agree
@st.composite
def _cases(draw):
    N = draw(st.integers(2, 7))
    shapes = draw(st.sampled_from([("box",), ("disc",), ("box", "disc")]))
    seed = draw(st.integers(0, 2**31 - 1))
    eps = draw(st.sampled_from([0.0, 0.05]))
    rng = np.random.default_rng(seed)
    robots = [Robot(f"r{k}", (0, 0, 0), (1, 1), shape=str(rng.choice(shapes)), size=float(rng.uniform(0.1, 0.4)))
              for k in range(N)]
    sc = _sc(robots, eps=eps)
    trajs = []
    for _ in range(N):
        m = int(rng.integers(1, 120))
        t = 0.1 * np.arange(m)
        xy = np.cumsum(rng.normal(scale=0.15, size=(m, 2)), axis=0) + rng.uniform(-2.5, 2.5, 2)
        trajs.append((t, xy))
    chunk = draw(st.sampled_from([0.3, 1.0, 2.0, 5.0]))
    return sc, trajs, chunk


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_cases(), st.sampled_from(["stl", "intersect"]), st.booleans())
def test_monitor_naive_and_vectorized_agree(case, mode, between):
    sc, trajs, chunk = case
    a = detect_conflicts(sc, trajs, mode=mode, between=between, method="hash", chunk_s=chunk)
    b = detect_conflicts(sc, trajs, mode=mode, between=between, method="naive")
    c = detect_conflicts(sc, trajs, mode=mode, between=between, method="monitor")
    assert a == b == c  # same intervals and bit-identical robustness


@settings(max_examples=40, deadline=None)
@given(_cases())
def test_conflict_free_means_continuously_safe(case):
    sc, trajs, _ = case
    t, P = common_grid(trajs, sc.dt)
    cs = detect_conflicts(sc, grid=(t, P))
    flagged = np.zeros((len(sc.robots),) * 2, bool)
    for c in cs:
        flagged[c.i, c.j] = True
    # dense resampling of every step: an unflagged pair is clear everywhere
    f = np.linspace(0, 1, 41)
    Q = (P[:, :-1, None] * (1 - f)[:, None] + P[:, 1:, None] * f[:, None]).reshape(len(P), -1, 2) \
        if P.shape[1] > 1 else P
    for i in range(len(P)):
        for j in range(i + 1, len(P)):
            ri, rj = sc.robots[i], sc.robots[j]
            mu = pair_clearance(Q[i], Q[j], ri.shape, ri.size, rj.shape, rj.size) - 2 * sc.epsilon
            if not flagged[i, j]:
                assert mu.min() >= -1e-9


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=4, max_size=4), st.sampled_from([0, 1, 2]),
       st.floats(0.05, 0.5), st.floats(0.05, 0.5))
def test_segment_minimum_is_exact(xs, kind, sb, r):
    D0 = np.array([xs[:2]])
    D1 = np.array([xs[2:]])
    args = (np.array([kind]), np.array([sb]), np.array([r]), np.array([0.1]))
    got = segment_min_clearance(D0, D1, *args)[0]
    tau = np.linspace(0, 1, 4001)[:, None]
    D = D0 + tau * (D1 - D0)
    # kind 0: ||D||_inf - off; 1: ||D||_2 - off; 2: box (half-width sb) vs disc (radius r) gap - off
    shapes = (("box", 0.0, "box", 0.0), ("disc", 0.0, "disc", 0.0), ("box", sb, "disc", r))[kind]
    dense = (pair_clearance(D, np.zeros(2), *shapes) - 0.1).min()
    assert got <= dense + 1e-12
    assert got >= dense - 2e-3 * math.hypot(*(D1 - D0)[0]) - 1e-12


def test_fifty_robots_thousand_steps_is_fast():
    import time

    rng = np.random.default_rng(1)
    robots = [_box(f"r{k}") for k in range(50)]
    sc = _sc(robots, eps=0.05)
    trajs = []
    for k in range(50):
        a, b = rng.uniform(-25, 25, 2), rng.uniform(-25, 25, 2)
        trajs.append(_line(a, b, 100.0))
    grid = common_grid(trajs, sc.dt)
    detect_conflicts(sc, grid=grid)
    t0 = time.perf_counter()
    for _ in range(5):
        fast = detect_conflicts(sc, grid=grid)
    per = (time.perf_counter() - t0) / 5
    assert fast == detect_conflicts(sc, grid=grid, method="naive")
    assert per < 0.1  # milliseconds in practice (docs/decisions/017-conflict-detection-method.md); generous for CI


# --------------------------------------------------------------------------- bad arguments
_SWAP = _sc([_box("a"), _box("b")])
_TRAJS = [_line((-2, 0), (2, 0), 4.0), _line((2, 0), (-2, 0), 4.0)]


_BAD_CONFLICT_CALLS = [
    ("mode", lambda: detect_conflicts(_SWAP, _TRAJS, mode="touch")),
    ("method", lambda: detect_conflicts(_SWAP, _TRAJS, method="quad")),
    ("trajectories", lambda: detect_conflicts(_SWAP, _TRAJS[:1])),
    ("mode", lambda: stl_pair_conflicts(_SWAP, _TRAJS, mode="touch")),
    ("trajectories", lambda: common_grid([(np.arange(3.0), np.zeros((2, 2)))], 0.1)),
]


@pytest.mark.parametrize("name, call", _BAD_CONFLICT_CALLS, ids=[n for n, _ in _BAD_CONFLICT_CALLS])
def test_bad_arguments_raise_parameter_error_naming_the_parameter(name, call):
    with pytest.raises(ParameterError, match=rf"^{name}: ") as err:
        call()
    assert isinstance(err.value, ValueError) and len(str(err.value).splitlines()) == 1


@pytest.mark.parametrize("mode", ["stl", "intersect"])
def test_focused_broad_phase_agrees_in_a_crowd(mode):
    # a few robots "replanned" in a team of 48 (the conflict tree's case): the direct box test of the
    # focused broad phase gives what the naive loop gives, with and without a robot subset
    rng = np.random.default_rng(7)
    N = 48
    robots = [Robot(f"r{k}", (0, 0, 0), (1, 1), shape=("box", "disc")[k % 2], size=float(rng.uniform(0.1, 0.4)))
              for k in range(N)]
    sc = _sc(robots, eps=0.05)
    trajs = []
    for _ in range(N):
        m = int(rng.integers(2, 150))
        t = 0.1 * np.arange(m)
        xy = np.cumsum(rng.normal(scale=0.2, size=(m, 2)), axis=0) + rng.uniform(-4, 4, 2)
        trajs.append((t, xy))
    full = detect_conflicts(sc, trajs, mode=mode, method="naive")
    assert len(full) > 20
    for inv in ([0], [5, 17], [1, 2, 3, 40, 47], list(range(6))):
        got = detect_conflicts(sc, trajs, mode=mode, involving=inv)
        assert got == [c for c in full if c.i in inv or c.j in inv]
        sub = list(range(0, N, 2))
        got = detect_conflicts(sc, trajs, mode=mode, involving=inv, robots=sub)
        assert got == [c for c in full if (c.i in inv or c.j in inv) and c.i in sub and c.j in sub]
