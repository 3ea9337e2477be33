"""Control-space kinodynamic RRT: the low level of the paper's RRT baselines.

Two planners with one set of semantics:

``rrt`` (:class:`VectorRRT`)
    A numpy kinodynamic RRT. Each iteration samples a target state, picks the
    nearest tree node and extends it with the best of ``control_samples``
    random constant accelerations held for 1..``max_control_steps`` steps,
    rolled out together (vectorized RK4) and checked together.
``ompl-rrt`` (:class:`OMPLRRT`)
    The same problem handed to OMPL's ``ompl.control.RRT`` (``ompl`` 2.x
    Python bindings, imported only when this planner runs). Its Python
    callbacks (propagator, validity checker, goal) cost one numpy call each,
    which limits it to a few thousand propagations per second; see
    ``bench/bench_rrt_overhead.py``.

The search state is ``(x, y, theta, v, omega, t)``: time is part of it, so the
tree can slow down or wait (``v_min = 0``) and time-indexed constraints are
checked at the right time. Controls are accelerations ``(a, alpha)`` in
``[-a_max, a_max] x [-alpha_max, alpha_max]`` held for a whole number of steps
of ``scenario.dt``; each step is one :func:`stlplan.dynamics.rk4_step` with the
accelerations saturated so that ``v`` and ``omega`` stay inside their bounds.

Validity (both planners)
    A state is valid when its footprint stays inside the bounds, clears static
    and moving obstacles by more than ``epsilon`` and clears every
    :class:`~stlplan.constraints.MovingFootprint` of the constraint set (whose
    margin is included) at the state's time, and ``t <= horizon``. Samples are
    ``dt`` apart and a trajectory is the linear interpolation between them, so
    every *segment* between two samples is checked, not only its ends: the
    clearance is Lipschitz along a segment (constant: the robot's displacement
    plus the fastest obstacle's speed times the step), which bounds its minimum
    from the two end values; segments too close to call are subdivided.
Goal
    A state is a goal state when braking from it (``v`` to ``v_min`` at
    ``a_max``, ``omega`` to 0 at ``alpha_max``) is valid, ends with
    ``||p - goal||_inf <= goal_radius`` before the horizon, and the robot can
    then rest there for good (moving obstacles and constraints included). The
    braking segment is appended to the returned plan, so it ends at rest.
Start
    The plan starts at the robot's start, at rest, at ``t = 0``; with
    ``start_time > 0`` the robot holds still there up to the first step at or
    after ``start_time`` (that stretch is checked too) and the search starts
    then. Plan times are multiples of ``dt``.

Both are deterministic for a seed (``ompl.util.RNG.setSeed`` for OMPL).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from ..constraints import ConstraintSet
from ..dynamics import rk4_step, rollout_commands, unicycle_stand_in
from ..geometry import World, pair_clearance, path_speed
from ..result import Status
from ..model import Robot, Scenario, Unicycle
from .base import Deadline, LowLevelPlan, LowLevelPlanner, register

__all__ = ["RRTParams", "VectorRRT", "OMPLRRT"]


@dataclass(frozen=True)
class RRTParams:
    """Parameters of the kinodynamic RRT (``rrt`` and ``ompl-rrt``).

    Attributes
    ----------
    goal_bias : float
        Probability that a target is sampled from the goal region (rest, any
        heading, any time) instead of the whole state space.
    min_control_steps, max_control_steps : int
        A control is held for a uniformly drawn number of steps of
        ``scenario.dt`` in this range (OMPL's min/max control duration).
    control_samples : int
        ``rrt`` only: random controls tried per extension; the one whose end
        state is nearest to the target wins (OMPL's
        ``SimpleDirectedControlSampler`` with k = 1 is ``control_samples=1``;
        the Python bindings do not let ``ompl-rrt`` change it).
    heading_weight, velocity_weight, time_weight : float
        Distance between states: ``||dp||_2 + heading_weight |dtheta| +
        velocity_weight ||(dv, domega)||_2 + time_weight |dt|`` (the OMPL
        compound-space weights of SO2, the (v, omega) space and time).
    check_resolution : float
        Metres: segments whose clearance the end values cannot certify are
        subdivided into pieces of about this length.
    max_subdivisions : int
        At most this many pieces per subdivided segment.
    batch : int
        ``rrt`` only: extensions per round; a round samples this many targets
        and extends each one's nearest node at once (vectorized), the new
        nodes joining the tree for the next round.
    time_limit : float
        Seconds, used when ``plan`` is called without a deadline.
    max_iterations : int
        ``rrt`` only: extensions before giving up with ``failed`` (0: no limit).
    """

    goal_bias: float = 0.05
    min_control_steps: int = 1
    max_control_steps: int = 10
    control_samples: int = 4
    batch: int = 16
    heading_weight: float = 0.3
    velocity_weight: float = 0.5
    time_weight: float = 0.05
    check_resolution: float = 0.01
    max_subdivisions: int = 16
    time_limit: float = 10.0
    max_iterations: int = 0

    def __post_init__(self):
        if not 0.0 <= self.goal_bias <= 1.0:
            raise ValueError("rrt: goal_bias must be in [0, 1]")
        if not 1 <= self.min_control_steps <= self.max_control_steps:
            raise ValueError("rrt: need 1 <= min_control_steps <= max_control_steps")
        if self.batch < 1:
            raise ValueError("rrt: batch must be >= 1")
        if self.control_samples < 1:
            raise ValueError("rrt: control_samples must be >= 1")
        if self.check_resolution <= 0 or self.max_subdivisions < 2:
            raise ValueError("rrt: check_resolution must be > 0 and max_subdivisions >= 2")


# --------------------------------------------------------------------------- shared problem
def _wrap(a):
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


class _Problem:
    """One robot's query: dynamics, validity of segments, goal test."""

    def __init__(self, robot: Robot, scenario: Scenario, constraints: ConstraintSet, P: RRTParams):
        self.robot, self.sc, self.P = robot, scenario, P
        self.lim: Unicycle = robot.dynamics
        self.shape, self.size = robot.shape, robot.size
        self.world = World(scenario)
        self.eps = scenario.epsilon
        self.dt = scenario.dt
        self.horizon = scenario.horizon
        self.k_max = int(math.floor(scenario.horizon / self.dt + 1e-9))
        self.k0 = int(math.ceil(robot.start_time / self.dt - 1e-9))
        self.goal = robot.goal_xy
        self.goal_r = scenario.goal_radius - 1e-9
        self.cons = list(constraints.items) if constraints else []
        speeds = [0.0]
        last = [scenario.horizon]
        for ob in scenario.dynamic_obstacles:  # (checked up to the horizon, like the verifier)
            speeds.append(path_speed(ob.times, ob.points))
        for c in self.cons:
            speeds.append(path_speed(c.t, c.xy))
            last.append(float(c.t[-1]))
            if math.isfinite(c.t_s):
                last.append(float(c.t_s))
        self.v_other = max(speeds)
        # resting at the goal is checked on the dt grid up to here, then once for all later times
        self.t_settle = max(last)
        self.moving = bool(scenario.dynamic_obstacles) or bool(self.cons)
        b = np.asarray(scenario.bounds, float)
        self.lo = b[:2] + self.size + self.eps  # the footprint inflated by epsilon stays inside
        self.hi = b[2:] - self.size - self.eps
        self.n_checks = 0  # points whose clearance was evaluated

    # ---------------------------------------------------------------- dynamics
    def step(self, S: np.ndarray, a: np.ndarray, al: np.ndarray) -> np.ndarray:
        """One step of length dt with accelerations saturated at the velocity bounds: (B,5)."""
        lim, h = self.lim, self.dt
        a = np.clip(a, (lim.v_min - S[:, 3]) / h, (lim.v_max - S[:, 3]) / h)
        al = np.clip(al, (-lim.omega_max - S[:, 4]) / h, (lim.omega_max - S[:, 4]) / h)
        out = rk4_step(S, a, al, h)
        out[:, 3] = np.clip(out[:, 3], lim.v_min, lim.v_max)
        out[:, 4] = np.clip(out[:, 4], -lim.omega_max, lim.omega_max)
        return out

    def brake_steps(self, S: np.ndarray) -> np.ndarray:
        """Steps needed to reach (v_min, 0) from states S (B,5): (B,) ints."""
        lim, h = self.lim, self.dt
        n = np.maximum((S[:, 3] - lim.v_min) / (lim.a_max * h), np.abs(S[:, 4]) / (lim.alpha_max * h))
        return np.ceil(n - 1e-9).astype(int).clip(0)

    def brake(self, S: np.ndarray, n: int) -> np.ndarray:
        """Braking rollouts of n steps from states S (B,5): (B, n+1, 5), ending at rest."""
        lim, h = self.lim, self.dt
        cmd = np.zeros((len(S), 2))
        cmd[:, 0] = lim.v_min
        out = rollout_commands(S, cmd, n, h, lim)
        if n > 0:
            last = self.brake_steps(S)
            for b in range(len(S)):
                out[b, last[b]:, 3] = lim.v_min
                out[b, last[b]:, 4] = 0.0
        return out

    # ---------------------------------------------------------------- validity
    def _clear(self, P: np.ndarray, t: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Clearance beyond what is demanded (> 0 is clear), positions P (N,2) at times t (N,).

        Static and moving obstacles count with ``epsilon``; a constraint counts
        when its interval overlaps [lo, hi] (the segment being checked).
        """
        self.n_checks += len(P)
        c = self.world.static_clearance(P, self.shape, self.size) - self.eps
        if self.world.dynamic:
            c = np.minimum(c, self.world.dynamic_clearance(P, t, self.shape, self.size) - self.eps)
        for con in self.cons:
            act = (hi >= con.t_s - 1e-9) & (lo <= con.t_e + 1e-9)
            if not np.any(act):
                continue
            cc = pair_clearance(P, con.position(t), self.shape, self.size, con.shape, con.size) - con.margin
            c = np.minimum(c, np.where(act, cc, np.inf))
        return c

    def in_bounds(self, P: np.ndarray) -> np.ndarray:
        return np.all((P >= self.lo - 1e-12) & (P <= self.hi + 1e-12), axis=-1)

    def points_ok(self, P: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Validity of single states, positions (N,2) at times (N,)."""
        return self.in_bounds(P) & (t <= self.horizon + 1e-9) & (self._clear(P, t, t, t) > 0)

    def segments_ok(self, P0: np.ndarray, P1: np.ndarray, t0: np.ndarray, t1: np.ndarray) -> np.ndarray:
        """Validity of the linear motions P0 -> P1 (N,2) during [t0, t1] (N,): (N,) bool."""
        P0, P1 = np.asarray(P0, float), np.asarray(P1, float)
        t0 = np.broadcast_to(np.asarray(t0, float), (len(P0),))
        t1 = np.broadcast_to(np.asarray(t1, float), (len(P0),))
        ok = self.in_bounds(P0) & self.in_bounds(P1) & (t1 <= self.horizon + 1e-9)
        if not np.any(ok):
            return ok
        idx = np.flatnonzero(ok)
        c = self._clear(np.concatenate([P0[idx], P1[idx]]), np.concatenate([t0[idx], t1[idx]]),
                        np.concatenate([t0[idx], t0[idx]]), np.concatenate([t1[idx], t1[idx]]))
        c0, c1 = c[:len(idx)], c[len(idx):]
        L = np.hypot(*(P1[idx] - P0[idx]).T) + self.v_other * (t1[idx] - t0[idx])
        good = (c0 > 0) & (c1 > 0)
        sure = good & (0.5 * (c0 + c1 - L) > 0)
        ok[idx] = sure
        unsure = np.flatnonzero(good & ~sure)
        if len(unsure):
            j = idx[unsure]
            Lu = L[unsure]
            m = int(min(self.P.max_subdivisions, max(2, math.ceil(float(Lu.max()) / self.P.check_resolution))))
            s = np.arange(1, m) / m  # interior points
            Pa, Pb = P0[j], P1[j]
            Q = Pa[:, None, :] + s[None, :, None] * (Pb - Pa)[:, None, :]
            tq = t0[j][:, None] + s[None, :] * (t1[j] - t0[j])[:, None]
            lo = np.broadcast_to(t0[j][:, None], tq.shape)
            hi = np.broadcast_to(t1[j][:, None], tq.shape)
            cq = self._clear(Q.reshape(-1, 2), tq.ravel(), lo.ravel(), hi.ravel()).reshape(len(j), m - 1)
            chain = np.concatenate([c0[unsure][:, None], cq, c1[unsure][:, None]], axis=1)
            lb = 0.5 * (chain[:, :-1] + chain[:, 1:] - (Lu / m)[:, None])
            ok[j] = np.all(chain > 0, axis=1) & np.all(lb > 0, axis=1)
        return ok

    def rollout_ok(self, X: np.ndarray, k0) -> np.ndarray:
        """Per-step validity of rollouts X (B, S+1, 5) starting at step(s) k0 (int or (B,)): (B, S) bool."""
        B, S1 = X.shape[:2]
        S = S1 - 1
        if S == 0:
            return np.ones((B, 0), bool)
        k0 = np.broadcast_to(np.asarray(k0), (B,))
        t = self.dt * (k0[:, None] + np.arange(S1)[None, :])
        P0 = X[:, :-1, :2].reshape(-1, 2)
        P1 = X[:, 1:, :2].reshape(-1, 2)
        return self.segments_ok(P0, P1, t[:, :-1].ravel(), t[:, 1:].ravel()).reshape(B, S)

    def rest_ok(self, p: np.ndarray, k: int) -> bool:
        """Resting at p from step k on stays clear (moving obstacles and constraints)."""
        if not self.moving:
            return True
        t_from = self.dt * k
        n = max(0, int(math.ceil((self.t_settle - t_from) / self.dt - 1e-9)))
        # (the grid's last time is clipped to the horizon, past which no segment is valid; the
        # open-ended check below covers all later times)
        t = np.minimum(t_from + self.dt * np.arange(n + 1), max(t_from, self.horizon))
        P = np.broadcast_to(p, (len(t), 2))
        if n > 0 and not np.all(self.segments_ok(P[:-1], P[1:], t[:-1], t[1:])):
            return False
        # from the last grid time on everything rests: one check with an open-ended window
        tl = np.array([t[-1]])
        return bool(self._clear(p[None], tl, tl, np.array([np.inf]))[0] > 0)

    # ---------------------------------------------------------------- goal
    def near_goal(self, S: np.ndarray) -> np.ndarray:
        """Cheap necessary condition for the goal test: (B,) bool."""
        v = S[:, 3] - self.lim.v_min
        reach = v * (v / (2 * self.lim.a_max) + 2 * self.dt) + self.lim.v_min * self.dt * (self.brake_steps(S) + 1)
        return np.max(np.abs(S[:, :2] - self.goal), axis=1) <= self.goal_r + reach

    def goal_brake(self, S: np.ndarray, k: int) -> np.ndarray | None:
        """Braking rollout (n+1, 5) from state S (5,) at step k when S is a goal state, else None."""
        hit = self.goal_brake_first(S[None], np.array([k]))
        return None if hit is None else hit[1]

    def goal_brake_first(self, S: np.ndarray, k: np.ndarray) -> tuple[int, np.ndarray] | None:
        """The first of states S (N,5) at steps k (N,) that is a goal state, with its braking rollout."""
        n = self.brake_steps(S)
        cand = np.flatnonzero(k + n <= self.k_max)
        if not len(cand):
            return None
        nm = int(n[cand].max())
        br = self.brake(S[cand], nm)  # a state at rest stays put: each row ends at its own rest
        end = br[:, -1, :2]
        inside = np.max(np.abs(end - self.goal), axis=1) <= self.goal_r
        cand, br = cand[inside], br[inside]
        if not len(cand):
            return None
        if nm > 0:
            good = np.all(self.rollout_ok(br, k[cand]), axis=1)
            cand, br = cand[good], br[good]
        for c, b in zip(cand, br):
            if self.rest_ok(b[-1, :2], int(k[c] + n[c])):
                return int(c), b[:int(n[c]) + 1]
        return None

    # ---------------------------------------------------------------- sampling
    def sample_targets(self, rng: np.random.Generator, n: int, goal: np.ndarray) -> np.ndarray:
        """n targets (x, y, theta, v, omega, t): uniform, or from the goal region where goal[i]."""
        lim = self.lim
        X = np.empty((n, 6))
        X[:, 0:2] = rng.uniform(self.lo, self.hi, size=(n, 2))
        X[:, 2] = rng.uniform(-np.pi, np.pi, size=n)
        X[:, 3] = rng.uniform(lim.v_min, lim.v_max, size=n)
        X[:, 4] = rng.uniform(-lim.omega_max, lim.omega_max, size=n)
        X[:, 5] = rng.uniform(self.dt * self.k0, max(self.horizon, self.dt * (self.k0 + 1)), size=n)
        g = np.flatnonzero(goal)
        if len(g):
            glo = np.maximum(self.goal - self.goal_r, self.lo)
            ghi = np.minimum(self.goal + self.goal_r, self.hi)
            X[g, 0:2] = rng.uniform(glo, np.maximum(ghi, glo), size=(len(g), 2))
            X[g, 3] = lim.v_min
            X[g, 4] = 0.0
            X[g, 2] = np.nan  # any heading, any time (see _weights)
        return X

    def stop_point(self, S: np.ndarray) -> np.ndarray:
        """Roughly where braking from states S (N,5) ends (straight along the heading): (N,2)."""
        v = S[:, 3]
        d = (v * v - self.lim.v_min ** 2) / (2.0 * self.lim.a_max)
        return S[:, :2] + d[:, None] * np.stack([np.cos(S[:, 2]), np.sin(S[:, 2])], axis=1)

    def distance_rows(self, S: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Distance from states S (N,5) at times t (N,) to targets x (N,6), row by row.

        A goal target (marked by a NaN heading) asks for a state whose braking
        stops at the target, whatever the heading and the time: its distance is
        that of the stop point plus the yaw rate term.
        """
        P = self.P
        g = np.isnan(x[:, 2])
        d = np.hypot(S[:, 0] - x[:, 0], S[:, 1] - x[:, 1])
        d += P.heading_weight * np.abs(_wrap(S[:, 2] - np.nan_to_num(x[:, 2])))
        d += P.velocity_weight * np.hypot(S[:, 3] - x[:, 3], S[:, 4] - x[:, 4])
        d += P.time_weight * np.abs(t - x[:, 5])
        if np.any(g):
            sp = self.stop_point(S[g])
            d[g] = np.hypot(sp[:, 0] - x[g, 0], sp[:, 1] - x[g, 1]) + P.velocity_weight * np.abs(S[g, 4])
        return d

    def distance_matrix(self, S: np.ndarray, t: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Distance from every state S (N,5) at times t (N,) to every target x (M,6): (M, N)."""
        P = self.P
        g = np.isnan(x[:, 2])
        d = np.empty((len(x), len(S)))
        u = ~g
        if np.any(u):
            xu = x[u]
            du = np.hypot(S[None, :, 0] - xu[:, 0, None], S[None, :, 1] - xu[:, 1, None])
            du += P.heading_weight * np.abs(_wrap(S[None, :, 2] - xu[:, 2, None]))
            du += P.velocity_weight * np.hypot(S[None, :, 3] - xu[:, 3, None], S[None, :, 4] - xu[:, 4, None])
            du += P.time_weight * np.abs(t[None, :] - xu[:, 5, None])
            d[u] = du
        if np.any(g):
            sp = self.stop_point(S)
            xg = x[g]
            d[g] = np.hypot(sp[None, :, 0] - xg[:, 0, None], sp[None, :, 1] - xg[:, 1, None]) \
                + P.velocity_weight * np.abs(S[None, :, 4])
        return d

    # ---------------------------------------------------------------- output
    def finish(self, path: np.ndarray, brake: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hold at the start up to k0, then ``path`` (from step k0), then ``brake`` (its first state is path[-1])."""
        S0 = path[0]
        states = np.concatenate([np.broadcast_to(S0, (self.k0, 5)), path, brake[1:]], axis=0).copy()
        states[:, 2] = np.unwrap(states[:, 2])
        states[:, 3] = np.clip(states[:, 3], self.lim.v_min, self.lim.v_max)
        states[:, 4] = np.clip(states[:, 4], -self.lim.omega_max, self.lim.omega_max)
        t = self.dt * np.arange(len(states))
        return t, states

    def start_check(self) -> str:
        """Why the start (held until k0) is invalid, or ''."""
        p = self.robot.start_xy
        if not self.points_ok(p[None], np.array([self.dt * self.k0]))[0]:
            return "start state is invalid"
        if self.k0 > 0:
            t = self.dt * np.arange(self.k0 + 1)
            P = np.broadcast_to(p, (len(t), 2))
            if not np.all(self.segments_ok(P[:-1], P[1:], t[:-1], t[1:])):
                return "start blocked before start_time"
        return ""


def _start_state(robot: Robot) -> np.ndarray:
    v0 = robot.dynamics.v_min
    return np.array([robot.start[0], robot.start[1], float(_wrap(robot.start[2])), v0, 0.0])


def _as_deadline(deadline, P: RRTParams) -> Deadline:
    if isinstance(deadline, Deadline):
        return deadline
    return Deadline(P.time_limit if deadline is None else float(deadline))


class _RRTBase(LowLevelPlanner):
    Params = RRTParams

    def plan(self, robot: Robot, scenario: Scenario, constraints: ConstraintSet | None = None, *,
             seed: int = 0, deadline: Deadline | float | None = None,
             warm: LowLevelPlan | None = None) -> LowLevelPlan:
        """Plan ``robot`` alone under time-indexed ``constraints`` (see the module docstring).

        ``warm`` is ignored: the RRTs always plan from the start, as K-CBS's RRT does."""
        P: RRTParams = self.params
        deadline = _as_deadline(deadline, P)
        t_start = time.perf_counter()
        robot = unicycle_stand_in(robot, scenario.dt)
        pb = _Problem(robot, scenario, constraints or ConstraintSet(), P)
        why = pb.start_check()
        S0 = _start_state(robot)
        br = None if why else pb.goal_brake(S0, pb.k0)
        if why:
            lp = LowLevelPlan(Status.FAILED, stats={"samples": 0, "tree_nodes": 1}, message=why)
        elif br is not None:  # braking from the start already ends in the goal region
            t, X = pb.finish(S0[None], br)
            lp = LowLevelPlan(Status.SOLVED, t, X, stats={"samples": 0, "tree_nodes": 1})
        else:
            lp = self._plan(pb, S0, seed, deadline)
        lp.stats["time_s"] = time.perf_counter() - t_start
        lp.stats["checks"] = pb.n_checks
        return lp

    def _plan(self, pb: _Problem, S0: np.ndarray, seed: int, deadline: Deadline) -> LowLevelPlan:  # pragma: no cover
        raise NotImplementedError


# --------------------------------------------------------------------------- numpy RRT
@register("rrt", params=RRTParams, summary="kinodynamic control-space RRT (one robot, numpy)")
class VectorRRT(_RRTBase):
    """Kinodynamic control-space RRT (one robot, numpy)."""

    def _plan(self, pb: _Problem, S0: np.ndarray, seed: int, deadline: Deadline) -> LowLevelPlan:
        P: RRTParams = self.params
        rng = np.random.default_rng(seed)
        lim = pb.lim
        K, B, M = P.max_control_steps, P.control_samples, P.batch
        stats = {"samples": 0, "tree_nodes": 1, "iterations": 0}
        tree = _Tree(S0, pb.k0, pb.dt)
        a_lo = np.array([-lim.a_max, -lim.alpha_max])
        a_hi = -a_lo
        it = 0
        while True:
            if deadline.expired():
                stats.update(tree_nodes=tree.n, iterations=it)
                return LowLevelPlan(Status.TIMEOUT, stats=stats, message="time limit reached")
            if P.max_iterations and it >= P.max_iterations:
                stats.update(tree_nodes=tree.n, iterations=it)
                return LowLevelPlan(Status.FAILED, stats=stats, message="iteration limit reached")
            # one round: M targets, each extends its nearest node with the best of B controls
            m_round = M if not P.max_iterations else min(M, P.max_iterations - it)
            it += m_round
            x = pb.sample_targets(rng, m_round, rng.random(m_round) < P.goal_bias)
            near = tree.nearest(pb, x)
            k_par = tree.k[near]
            steps = int(min(K, pb.k_max - int(k_par.min())))
            if steps < P.min_control_steps:
                continue
            R = m_round * B
            U = rng.uniform(a_lo, a_hi, size=(R, 2))
            dur = rng.integers(P.min_control_steps, K + 1, size=R)
            X = np.empty((R, steps + 1, 5))
            X[:, 0] = np.repeat(tree.S[near], B, axis=0)
            for j in range(steps):
                X[:, j + 1] = pb.step(X[:, j], U[:, 0], U[:, 1])
            kk = np.repeat(k_par, B)
            stats["samples"] += R * steps
            ok = pb.rollout_ok(X, kk)
            bad = ~ok
            prefix = np.where(bad.any(axis=1), bad.argmax(axis=1), steps)
            use = np.minimum(np.minimum(dur, prefix), pb.k_max - kk)  # valid steps, within the horizon
            # each extension takes the candidate whose end state is nearest to its target
            ends = X[np.arange(R), use]
            xt = np.repeat(x, B, axis=0)
            dc = pb.distance_rows(ends, pb.dt * (kk + use), xt)
            dc[use < P.min_control_steps] = np.inf
            dc = dc.reshape(m_round, B)
            best = np.argmin(dc, axis=1)
            rows = np.arange(m_round) * B + best
            keep = np.isfinite(dc[np.arange(m_round), best])
            for r, e in zip(rows[keep], np.flatnonzero(keep)):
                m = int(use[r])
                new = X[r, 1:m + 1]
                parent = int(near[e])
                k1 = int(kk[r])
                cand = np.flatnonzero(pb.near_goal(new))
                if len(cand):
                    hit = pb.goal_brake_first(new[cand], k1 + 1 + cand)
                    if hit is not None:
                        j, brk = hit
                        path = np.concatenate([tree.path_to(parent), new[:cand[j] + 1]], axis=0)
                        t, Xs = pb.finish(path, brk)
                        stats.update(tree_nodes=tree.n + 1, iterations=it)
                        return LowLevelPlan(Status.SOLVED, t, Xs, stats=stats)
                tree.add(new, k1 + m, parent)


class _Tree:
    """Nodes (motion end states) with the states of the motion that led to each."""

    def __init__(self, S0: np.ndarray, k0: int, dt: float):
        cap = 1024
        self.dt = dt
        self.S = np.empty((cap, 5))
        self.k = np.empty(cap, np.int64)
        self.parent = np.empty(cap, np.int64)
        self.lo = np.empty(cap, np.int64)
        self.len = np.empty(cap, np.int64)
        self.buf = np.empty((cap * 4, 5))
        self.nbuf = 0
        self.S[0], self.k[0], self.parent[0], self.lo[0], self.len[0] = S0, k0, -1, 0, 0
        self.n = 1

    def add(self, seg: np.ndarray, k: int, parent: int) -> None:
        n, m = self.n, len(seg)
        if n == len(self.S):
            cap = 2 * n
            self.S = np.resize(self.S, (cap, 5))
            for a in ("k", "parent", "lo", "len"):
                setattr(self, a, np.resize(getattr(self, a), cap))
        if self.nbuf + m > len(self.buf):
            self.buf = np.resize(self.buf, (2 * len(self.buf) + m, 5))
        self.buf[self.nbuf:self.nbuf + m] = seg
        self.S[n], self.k[n], self.parent[n], self.lo[n], self.len[n] = seg[-1], k, parent, self.nbuf, m
        self.nbuf += m
        self.n += 1

    def nearest(self, pb: "_Problem", x: np.ndarray) -> np.ndarray:
        """Index of the nearest node to each target x (M,6): (M,)."""
        n = self.n
        return np.argmin(pb.distance_matrix(self.S[:n], self.dt * self.k[:n], x), axis=1)

    def path_to(self, i: int) -> np.ndarray:
        segs = []
        while i > 0:
            segs.append(self.buf[self.lo[i]:self.lo[i] + self.len[i]])
            i = int(self.parent[i])
        segs.append(self.S[0][None])
        return np.concatenate(segs[::-1], axis=0)


# --------------------------------------------------------------------------- OMPL RRT
def _ompl_seed(seed: int) -> int:
    return int(seed) % 4294967295 + 1  # OMPL seeds must be positive 32-bit


@register("ompl-rrt", params=RRTParams, summary="kinodynamic control-space RRT (one robot, OMPL)")
class OMPLRRT(_RRTBase):
    """Kinodynamic control-space RRT (one robot, OMPL's ompl.control.RRT)."""

    def _plan(self, pb: _Problem, S0: np.ndarray, seed: int, deadline: Deadline) -> LowLevelPlan:
        from ompl import base as ob
        from ompl import control as oc
        from ompl import util as ou

        P: RRTParams = self.params
        lim = pb.lim
        stats = {"samples": 0, "tree_nodes": 1, "propagations": 0, "validity_checks": 0}

        old_level = ou.getLogLevel()
        ou.setLogLevel(ou.LOG_NONE)
        try:
            # OMPL hands every RNG made after this a seed from a generator seeded here
            # (it complains, harmlessly, when RNGs were made before): make everything after it
            ou.RNG.setSeed(_ompl_seed(seed))
            return self._solve_ompl(ob, oc, pb, P, lim, S0, seed, deadline, stats)
        finally:
            ou.setLogLevel(old_level)

    def _solve_ompl(self, ob, oc, pb, P, lim, S0, seed, deadline, stats):
        dt = pb.dt
        t0 = dt * pb.k0
        space = ob.CompoundStateSpace()
        se2 = ob.SE2StateSpace()
        bnd = ob.RealVectorBounds(2)
        bnd.low = [float(pb.lo[0]), float(pb.lo[1])]  # (bnd.low[0] = ... would change a copy)
        bnd.high = [float(pb.hi[0]), float(pb.hi[1])]
        se2.setBounds(bnd)
        se2.setSubspaceWeight(1, P.heading_weight)
        vw = ob.RealVectorStateSpace(2)
        b2 = ob.RealVectorBounds(2)
        b2.low = [lim.v_min, -lim.omega_max]
        b2.high = [max(lim.v_max, lim.v_min + 1e-9), lim.omega_max]
        vw.setBounds(b2)
        ts = ob.RealVectorStateSpace(1)
        b3 = ob.RealVectorBounds(1)
        b3.low = [t0]
        b3.high = [max(pb.horizon, t0 + dt)]
        ts.setBounds(b3)
        space.addSubspace(se2, 1.0)
        space.addSubspace(vw, P.velocity_weight)
        space.addSubspace(ts, P.time_weight)
        cspace = oc.RealVectorControlSpace(space, 2)
        cb = ob.RealVectorBounds(2)
        cb.low = [-lim.a_max, -lim.alpha_max]
        cb.high = [lim.a_max, lim.alpha_max]
        cspace.setBounds(cb)
        si = oc.SpaceInformation(space, cspace)
        counts = [0, 0]
        horizon = pb.horizon
        copy_in = space.copyFromReals
        a_buf, al_buf = np.empty(1), np.empty(1)
        S_buf = np.empty((1, 5))

        def propagate(s, c, duration, out):
            # one RK4 step (OMPL calls this once per step of dt); the segment is checked here
            # and an invalid one is marked by a negative time, which the validity checker rejects
            counts[0] += 1
            p, q = s[0], s[1]
            t = s[2][0]
            S_buf[0, 0], S_buf[0, 1], S_buf[0, 2], S_buf[0, 3], S_buf[0, 4] = p.getX(), p.getY(), p.getYaw(), q[0], q[1]
            a_buf[0], al_buf[0] = c[0], c[1]
            S1 = pb.step(S_buf, a_buf, al_buf)
            t1 = t + duration
            ok = t >= 0 and bool(pb.segments_ok(S_buf[:, :2], S1[:, :2], np.array([t]), np.array([t1]))[0])
            x, y, th, v, w = S1[0].tolist()
            copy_in(out, [x, y, math.remainder(th, 2 * math.pi), v, w, t1 if ok else -1.0])

        def valid(s):
            counts[1] += 1
            t = s[2][0]
            if t < 0 or t > horizon + 1e-9:
                return False
            p = s[0]
            return bool(pb.points_ok(np.array([[p.getX(), p.getY()]]), np.array([t]))[0])

        si.setStatePropagator(propagate)
        si.setStateValidityChecker(valid)
        si.setPropagationStepSize(dt)
        si.setMinMaxControlDuration(P.min_control_steps, P.max_control_steps)
        si.setup()

        grng = np.random.default_rng(seed)
        glo = np.maximum(pb.goal - pb.goal_r, pb.lo)
        ghi = np.maximum(np.minimum(pb.goal + pb.goal_r, pb.hi), glo)
        t_hi = max(pb.horizon, t0 + dt)
        found = {}

        def state_vec(s):
            p, q = s[0], s[1]
            return np.array([p.getX(), p.getY(), p.getYaw(), q[0], q[1]]), s[2][0]

        class Goal(ob.GoalSampleableRegion):
            """||p - goal||_inf <= goal_radius after braking, valid braking and rest."""

            def distanceGoal(self, s):
                S, t = state_vec(s)
                d = max(0.0, float(np.max(np.abs(S[:2] - pb.goal))) - pb.goal_r)
                if t < 0 or not pb.near_goal(S[None])[0]:
                    return d + 1e-3
                k = int(round(t / dt))
                br = pb.goal_brake(S, k)
                if br is None:
                    return d + 1e-3
                found[k, tuple(S.tolist())] = br
                return 0.0

            def sampleGoal(self, s):
                x, y = grng.uniform(glo, ghi)
                copy_in(s, [float(x), float(y), float(grng.uniform(-np.pi, np.pi)), lim.v_min, 0.0,
                            float(grng.uniform(t0, t_hi))])

            def maxSampleCount(self):
                return 1 << 30

        goal = Goal(si)
        # distanceGoal is 0 exactly on goal states and >= 1e-3 elsewhere; a threshold of
        # exactly 0 never counts as satisfied in these bindings, so give it a hair
        goal.setThreshold(1e-6)
        start = space.allocState()
        copy_in(start, [float(S0[0]), float(S0[1]), float(S0[2]), float(S0[3]), float(S0[4]), t0])
        pdef = ob.ProblemDefinition(si)
        pdef.addStartState(start)
        pdef.setGoal(goal)
        planner = oc.RRT(si)
        planner.setGoalBias(P.goal_bias)
        planner.setProblemDefinition(pdef)
        planner.setup()
        remaining = deadline.remaining()
        status = None
        if remaining > 0:
            status = planner.solve(ob.timedPlannerTerminationCondition(remaining))
        pd = ob.PlannerData(si)
        planner.getPlannerData(pd)
        stats["tree_nodes"] = int(pd.numVertices())
        stats["propagations"], stats["validity_checks"] = counts
        stats["samples"] = counts[0] + counts[1]
        if status is None or not pdef.hasExactSolution():
            msg = status.asString() if status is not None else "no time left"
            if deadline.expired() or status is None or status.getStatus() == ob.PlannerStatus.TIMEOUT:
                return LowLevelPlan(Status.TIMEOUT, stats=stats, message=f"time limit reached ({msg})")
            return LowLevelPlan(Status.FAILED, stats=stats, message=f"OMPL: {msg}")
        path = pdef.getSolutionPath()
        path.interpolate()
        rows = []
        for i in range(path.getStateCount()):
            rows.append(state_vec(path.getState(i)))
        X = np.array([r[0] for r in rows])
        tl = rows[-1][1]
        key = (int(round(tl / dt)), tuple(X[-1].tolist()))
        br = found.get(key)
        if br is None:
            br = pb.goal_brake(X[-1], key[0])
        if br is None:  # cannot happen: the goal test accepted this state
            return LowLevelPlan(Status.FAILED, stats=stats, message="OMPL's goal state fails the goal test")
        t, Xs = pb.finish(X, br)
        return LowLevelPlan(Status.SOLVED, t, Xs, stats=stats)
