"""Robot dynamics (stlplan.dynamics): RK4 against an independent integration of the unicycle, the five limits
under any command, broadcasting, closed-loop steering, the single integrator and its unicycle stand-in."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from stlplan.dynamics import (STATE_DIM, rk4_step, rollout_commands, rollout_single_integrator, steer_to,
                              unicycle_stand_in)
from stlplan.model import Robot, SingleIntegrator, Unicycle

BACKENDS = ("compiled", "numpy")


def _exact(S0, a, alpha, h):
    """The unicycle x' = v cos(theta), y' = v sin(theta), theta' = omega, v' = a_k, omega' = alpha_k (constant
    in step k) at the step ends, by scipy's DOP853 at tolerance 1e-13, step by step (the accelerations jump
    between steps): (len(a) + 1, 5)."""
    out = [np.asarray(S0, float)]
    z = np.asarray(S0[:3], float)
    v, w = float(S0[3]), float(S0[4])
    for ak, alk in zip(a, alpha):
        def f(t, q, v=v, w=w, ak=ak, alk=alk):
            return [(v + ak * t) * math.cos(q[2]), (v + ak * t) * math.sin(q[2]), w + alk * t]

        z = solve_ivp(f, (0.0, h), z, method="DOP853", rtol=1e-13, atol=1e-13).y[:, -1]
        v, w = v + ak * h, w + alk * h
        out.append(np.r_[z, v, w])
    return np.array(out)


def _starts(rng, n, lim=Unicycle()):
    """n start states inside the limits."""
    return np.column_stack([rng.uniform(-2, 2, (n, 2)), rng.uniform(-np.pi, np.pi, n),
                            rng.uniform(lim.v_min, lim.v_max, n), rng.uniform(-lim.omega_max, lim.omega_max, n)])


# --------------------------------------------------------------------------- RK4 against the exact motion
def test_rk4_step_has_fourth_order_error():
    """Constant accelerations over T = 3 s: the position error of RK4 against the exact motion is below
    0.1 T h^4 m (the limits' order of magnitude; measured up to 0.06 T h^4), and halving the step divides it
    by at least 12 (fourth order: 16 asymptotically)."""
    rng = np.random.default_rng(0)
    T, steps = 3.0, (0.2, 0.1, 0.05)
    err = np.zeros((12, len(steps)))
    for c in range(len(err)):
        S0 = _starts(rng, 1)[0]
        a, al = rng.uniform(-0.5, 0.5), rng.uniform(-2.0, 2.0)

        def f(t, q):
            return [(S0[3] + a * t) * math.cos(q[2]), (S0[3] + a * t) * math.sin(q[2]), S0[4] + al * t]

        t_fine = np.linspace(0.0, T, int(round(T / steps[-1])) + 1)
        ref = solve_ivp(f, (0.0, T), S0[:3], method="DOP853", rtol=1e-13, atol=1e-13, t_eval=t_fine).y.T
        for i, h in enumerate(steps):
            n = int(round(T / h))
            X = [S0[None]]
            for _ in range(n):
                X.append(rk4_step(X[-1], np.array([a]), np.array([al]), h))
            X = np.concatenate(X)
            stride = int(round(h / steps[-1]))
            err[c, i] = np.abs(X[:, :3] - ref[::stride]).max()
            # v and omega are exact (linear in time)
            assert np.allclose(X[:, 3], S0[3] + a * h * np.arange(n + 1), rtol=0, atol=1e-12)
            assert np.allclose(X[:, 4], S0[4] + al * h * np.arange(n + 1), rtol=0, atol=1e-12)
    assert np.all(err <= 0.1 * T * np.array(steps) ** 4)
    assert np.all(err[:, :-1] >= 12 * err[:, 1:])


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("h, steps", [(0.1, 30), (0.25, 12), (0.05, 40)])
def test_rollout_follows_the_exact_unicycle(backend, h, steps):
    """Velocity commands tracked at the largest admissible acceleration: the positions of the rollout are
    the exact motion under those accelerations (taken from the commands by the tracking law, independently
    of the rollout) within RK4's error bound 0.1 T h^4."""
    lim = Unicycle()
    rng = np.random.default_rng(int(h * 100) + steps)
    S0 = _starts(rng, 4, lim)
    cmd = rng.uniform([-0.5, -1.5], [1.5, 1.5], (4, 2))
    X = rollout_commands(S0, cmd, steps, h, lim, backend=backend)
    assert X.shape == (4, steps + 1, STATE_DIM)
    for b in range(4):
        cv, cw = np.clip(cmd[b, 0], lim.v_min, lim.v_max), np.clip(cmd[b, 1], -lim.omega_max, lim.omega_max)
        v, w, a, al = S0[b, 3], S0[b, 4], [], []
        for _ in range(steps):
            a.append(np.clip((cv - v) / h, -lim.a_max, lim.a_max))
            al.append(np.clip((cw - w) / h, -lim.alpha_max, lim.alpha_max))
            v, w = v + h * a[-1], w + h * al[-1]
        ref = _exact(S0[b], a, al, h)
        assert np.abs(X[b, :, :3] - ref[:, :3]).max() <= 0.1 * (steps * h) * h ** 4
        assert np.allclose(X[b, :, 3:], ref[:, 3:], rtol=0, atol=1e-12)


# --------------------------------------------------------------------------- the five limits under any command
_limits = st.builds(lambda v_min, dv, a_max, omega_max, alpha_max: Unicycle(v_min, v_min + dv, a_max, omega_max,
                                                                            alpha_max),
                    st.floats(0.0, 0.5), st.floats(0.1, 2.0), st.floats(0.05, 3.0), st.floats(0.1, 3.0),
                    st.floats(0.1, 5.0))


@settings(max_examples=60, deadline=None)
@given(lim=_limits, h=st.floats(0.02, 0.5), steps=st.integers(1, 40), seed=st.integers(0, 2 ** 32 - 1))
def test_rollouts_track_commands_within_every_limit(lim, h, steps, seed):
    """Random limits, steps, starts inside the limits and commands (beyond the limits too): v stays in
    [v_min, v_max], |omega| <= omega_max, |dv/dt| <= a_max, |domega/dt| <= alpha_max; v and omega move
    toward the clipped command by the largest admissible step and then hold it; both backends agree."""
    rng = np.random.default_rng(seed)
    B = 16
    S0 = _starts(rng, B, lim)
    cmd = rng.uniform([lim.v_min - 1, -2 * lim.omega_max], [lim.v_max + 1, 2 * lim.omega_max], (B, 2))
    out = {be: rollout_commands(S0, cmd, steps, h, lim, backend=be) for be in BACKENDS}
    assert np.allclose(out["compiled"], out["numpy"], rtol=1e-12, atol=1e-12)
    tol = 1e-9
    for X in out.values():
        v, w = X[:, :, 3], X[:, :, 4]
        assert np.all(v >= lim.v_min) and np.all(v <= lim.v_max)
        assert np.all(np.abs(w) <= lim.omega_max)
        assert np.all(np.abs(np.diff(v, axis=1)) <= lim.a_max * h + tol)
        assert np.all(np.abs(np.diff(w, axis=1)) <= lim.alpha_max * h + tol)
        k = np.arange(steps + 1)[None]
        for col, c, rate in ((3, np.clip(cmd[:, 0], lim.v_min, lim.v_max), lim.a_max),
                             (4, np.clip(cmd[:, 1], -lim.omega_max, lim.omega_max), lim.alpha_max)):
            gap = np.abs(S0[:, col] - c)[:, None]
            assert np.allclose(np.abs(X[:, :, col] - c[:, None]), np.maximum(gap - k * rate * h, 0.0), rtol=0,
                               atol=tol)


@pytest.mark.parametrize("backend", BACKENDS)
def test_one_start_state_is_broadcast_to_every_command(backend):
    lim = Unicycle()
    rng = np.random.default_rng(4)
    S0 = _starts(rng, 1, lim)[0]
    cmd = rng.uniform([-0.2, -1.0], [1.2, 1.0], (25, 2))
    X = rollout_commands(S0, cmd, 10, 0.1, lim, backend=backend)
    assert X.shape == (25, 11, STATE_DIM) and np.all(X[:, 0] == S0)
    assert np.array_equal(X, rollout_commands(S0[None], cmd, 10, 0.1, lim, backend=backend))
    assert np.array_equal(X, rollout_commands(np.tile(S0, (25, 1)), cmd, 10, 0.1, lim, backend=backend))
    for b in (0, 13, 24):  # each row is the rollout of its command alone
        assert np.array_equal(X[b], rollout_commands(S0, cmd[b], 10, 0.1, lim, backend=backend)[0])


# --------------------------------------------------------------------------- closed-loop steering
@pytest.mark.parametrize("S0, goal", [([0, 0, 0, 0, 0], [3, 2]), ([1, 1, 2.5, 0.6, 0.3], [-1, 0.5]),
                                      ([0, 0, 0, 0, 0], [0.3, 0])])
def test_steer_to_rests_in_tolerance_within_limits(S0, goal):
    lim = Unicycle()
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


def test_steer_to_gives_up_when_the_steps_do_not_suffice():
    assert steer_to(np.zeros(5), [5, 0], 0.1, Unicycle(), 0.1, 20) is None  # too few steps to arrive


def test_steer_to_follows_a_guide():
    """A guide that sends the robot north first (a detour) is followed: the path bends through y > 1 on its
    way to a goal due east, and still ends at rest within the tolerance."""
    goal, via = np.array([4.0, 0.0]), np.array([2.0, 1.5])

    def guide(x, y):  # (distance, heading) via (2, 1.5) until x > 1.8, then straight to the goal
        if x < 1.8:
            return math.hypot(*(via - [x, y])) + math.hypot(*(goal - via)), math.atan2(via[1] - y, via[0] - x)
        return math.hypot(*(goal - [x, y])), math.atan2(goal[1] - y, goal[0] - x)

    lim = Unicycle()
    X = steer_to(np.zeros(5), goal, 0.1, lim, 0.1, 600, guide=guide)
    straight = steer_to(np.zeros(5), goal, 0.1, lim, 0.1, 600)
    assert X is not None and straight is not None
    assert X[:, 1].max() > 1.0 and np.abs(straight[:, 1]).max() < 0.05
    assert np.max(np.abs(X[-1, :2] - goal)) <= 0.1 and X[-1, 3] == 0.0 and X[-1, 4] == 0.0


# --------------------------------------------------------------------------- single integrator and its stand-in
@pytest.mark.parametrize("norm", ["2", "inf"])
def test_single_integrator_rollouts_respect_their_norm(norm):
    lim = SingleIntegrator(0.8, norm)
    rng = np.random.default_rng(len(norm))
    vel = rng.uniform(-1.5, 1.5, (200, 2))
    P0 = np.array([1.0, -2.0])
    X = rollout_single_integrator(P0, vel, 7, 0.25, lim)
    assert X.shape == (200, 8, 2) and np.all(X[:, 0] == P0)
    u = np.diff(X, axis=1) / 0.25
    assert np.allclose(u, u[:, :1], rtol=0, atol=1e-12)  # constant velocity
    u = u[:, 0]
    size = np.abs(u).max(axis=1) if norm == "inf" else np.hypot(u[:, 0], u[:, 1])
    assert np.all(size <= 0.8 + 1e-12)
    inside = (np.abs(vel).max(axis=1) if norm == "inf" else np.hypot(vel[:, 0], vel[:, 1])) <= 0.8
    assert inside.any() and (~inside).any()
    assert np.allclose(u[inside], vel[inside], rtol=0, atol=1e-12)  # admissible velocities are kept
    assert np.allclose(size[~inside], 0.8)  # the others are brought to the limit ...
    if norm == "2":  # ... along their own direction
        assert np.allclose(u[~inside] * np.hypot(*vel[~inside].T)[:, None] / 0.8, vel[~inside])
    else:  # ... coordinate by coordinate
        assert np.allclose(u, np.clip(vel, -0.8, 0.8), rtol=0, atol=1e-12)
    # one start per velocity
    P = rng.uniform(0, 5, (200, 2))
    assert np.allclose(rollout_single_integrator(P, vel, 7, 0.25, lim)[:, :, :] - P[:, None], X - P0, atol=1e-12)


def test_stand_in_of_a_unicycle_is_the_robot_itself():
    r = Robot("a", (1.0, 1.0, 0.0), (9.0, 9.0))
    assert unicycle_stand_in(r, 0.1) is r


@pytest.mark.parametrize("norm", ["2", "inf"])
@pytest.mark.parametrize("v_max, dt", [(0.8, 0.1), (1.5, 0.25), (0.3, 0.05)])
def test_stand_in_of_a_single_integrator(norm, v_max, dt):
    """The stand-in: the same robot with unicycle limits v in [0, v_max], full speed or rest in two steps,
    half a circle in four, full turn rate in two; every rollout of it moves no faster than v_max, in the
    2-norm and so in the inf-norm: a path the single integrator can follow."""
    r = Robot("a", (1.0, 2.0, 0.5), (8.0, 3.0), shape="disc", size=0.3, start_time=1.0,
              dynamics=SingleIntegrator(v_max, norm))
    s = unicycle_stand_in(r, dt)
    d = s.dynamics
    assert isinstance(d, Unicycle) and d.model == "unicycle"
    assert (s.name, s.start, s.goal, s.shape, s.size, s.start_time) == (r.name, r.start, r.goal, r.shape, r.size,
                                                                        r.start_time)
    assert d.v_min == 0.0 and d.v_max == v_max
    assert d.a_max * 2 * dt == pytest.approx(v_max)
    assert d.omega_max * 4 * dt == pytest.approx(math.pi)
    assert d.alpha_max * 2 * dt == pytest.approx(d.omega_max)
    # from rest to full speed and back to rest in two steps each
    X = rollout_commands(np.zeros(5), np.array([[v_max, d.omega_max]]), 2, dt, d)[0]
    assert X[2, 3] == pytest.approx(v_max) and X[2, 4] == pytest.approx(d.omega_max)
    assert np.allclose(rollout_commands(X[2], np.zeros((1, 2)), 2, dt, d)[0, 2, 3:], 0.0, rtol=0, atol=1e-12)
    # random rollouts: chord speeds within v_max (2-norm, hence inf-norm)
    rng = np.random.default_rng(int(100 * v_max))
    S0 = _starts(rng, 50, d)
    P = rollout_commands(S0, rng.uniform([-0.5, -2 * d.omega_max], [2 * v_max, 2 * d.omega_max], (50, 2)), 20, dt,
                         d)[:, :, :2]
    step = np.diff(P, axis=1) / dt
    assert np.all(np.hypot(step[..., 0], step[..., 1]) <= v_max * (1 + 1e-9))


# --------------------------------------------------------------------------- bad arguments
@pytest.mark.parametrize("S0, cmd, kw, match", [
    (np.zeros((2, 5)), np.zeros((3, 2)), {}, "S0"),  # neither one start nor one per command
    (np.zeros((2, 5)), np.zeros((3, 2)), {"backend": "numpy"}, "S0"),
    (np.zeros(5), np.zeros((3, 2)), {"backend": "cuda"}, "backend"),
    (np.zeros(4), np.zeros((3, 2)), {}, None),  # not a state
    (np.zeros(5), np.zeros(3), {}, None),  # not (v, omega) pairs
], ids=["starts", "starts-numpy", "backend", "state", "commands"])
def test_bad_rollout_arguments_are_refused(S0, cmd, kw, match):
    with pytest.raises(ValueError, match=match):
        rollout_commands(S0, cmd, 5, 0.1, Unicycle(), **kw)


@pytest.mark.parametrize("steps", [-1, 2.5, True], ids=["negative", "fraction", "bool"])
@pytest.mark.parametrize("backend", ["compiled", "numpy"])
def test_rollout_steps_must_be_a_non_negative_integer(steps, backend):
    """A negative count once made the compiled kernel write past its output array."""
    from stlplan.errors import ParameterError

    with pytest.raises(ParameterError, match="steps: must be a non-negative integer"):
        rollout_commands(np.zeros(5), np.zeros((3, 2)), steps, 0.1, Unicycle(), backend=backend)
    assert rollout_commands(np.zeros(5), np.zeros((3, 2)), 0, 0.1, Unicycle(), backend=backend).shape == (3, 1, 5)


def test_steer_to_refuses_a_partial_state():
    with pytest.raises(ValueError):
        steer_to(np.zeros(4), [1.0, 1.0], 0.1, Unicycle(), 0.1, 10)
