"""cBOT: constrained Bayesian-optimization tree search (the paper's Algorithm 1).

The tree is rooted at the start state; each iteration works at one node:

1. **Planning window** (eq. 8): controls are velocity commands ``u = (v, omega)``
   in the ellipse ``||(u - u_bar) / (a_max T, alpha_max T)|| <= window_scale``
   around the node's current velocity ``u_bar`` (``T`` = ``extend_time``), so
   every command is reachable within one extension under the acceleration
   bounds; commands are clipped to the velocity limits. The GP works in the
   window's normalized coordinates ``z`` (unit disc).
2. **Samples**: ``n_samples`` space-filling points (a scrambled Sobol set,
   randomly rotated each window) plus ``z = 0`` are rolled out with RK4
   (vectorized) over ``lookahead_time``. Each gets the objective
   ``J(u)`` = cost-to-go (geodesic distance to the goal, :mod:`stlplan.
   costtogo`) from the point where the robot would come to rest after the
   rollout, plus ``smooth_weight * ||z||^2``; and continuous constraint
   margins ``c_k(u) <= 0``: static clearance (bounds, obstacles, moving
   obstacles) and clearance to the time-indexed constraints (other robots).
3. **GP models** of J and of every c_k (squared-exponential ARD kernel),
   hyperparameters by marginal likelihood: warm-started from the previous
   window and refined by a few quasi-Newton (compiled BFGS) steps every
   ``hyper_every`` windows;
   the outputs share one kernel so that one Cholesky serves all of them.
4. **CEI** (eqs. 11-13) on a dense candidate set in the window (``n_candidates``
   Sobol points plus the samples); the best control (or, with probability
   ``explore_prob``, a random likely-feasible one) is rolled out (eq. 15) and
   the extension segment is checked against the STL obstacle specification
   ``AND_o G(dist(p, o) > d_min)`` and the time-indexed constraints
   ``G[t_s,t_e](||p - q(t)||_inf > d)``, with a between-samples margin. If it
   holds, the tree grows and the search continues from the new node, else
   from a random valid node of the tree.
5. **Goal**: a node counts when braking from it (max deceleration) ends at rest
   inside the goal region, collision-free, and the parked robot stays clear of
   every constraint afterwards; or when a closed-loop approach from it
   (:func:`stlplan.dynamics.steer_to` along the cost-to-go descent, tried
   from new nodes within ``connect_dist`` of the goal) passes the same checks.
   The returned trajectory ends at rest there.

Time is part of the search state (every node has a time on the ``dt`` grid)
so slowing down and waiting (``v_min = 0``) are possible.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np

from .. import kernels
from ..constraints import ConstraintSet
from ..costtogo import CostToGo
from ..dynamics import rollout_commands, steer_to, unicycle_stand_in
from ..geometry import World, path_speed
from ..guide import SpaceTimeLead
from ..qmc import scrambled_sobol
from ..gp import best_feasible, constrained_ei, fit_many, probability_of_feasibility, single_threaded_blas
from ..result import Status
from ..model import Robot, Scenario, Unicycle
from .base import Deadline, LowLevelPlan, LowLevelPlanner, check_param, register

__all__ = ["CBOTParams", "CBOTPlanner"]


CROWD = {"lead_shape": "short", "lead_retreat": 0.05, "lead_weight": 4.0, "lookahead_time": 3.0,
         "restart_time": 1.5}


_NO_FIELD = np.zeros((2, 2))  # the kernel's grid argument where the cost-to-go is the straight distance


@dataclass(frozen=True)
class CBOTParams:
    """Parameters of cBOT (defaults tuned by ``bench/bench_single.py``, see bench/RESULTS.md).

    Attributes
    ----------
    n_samples : int
        p, controls sampled and rolled out per window (plus ``z = 0``).
    n_candidates : int
        Size of the dense candidate set on which CEI is maximized.
    extend_time : float
        Seconds of each tree extension (Delta t of eq. 15).
    lookahead_time : float
        Seconds each sample is rolled out to evaluate J and c_k.
    window_scale : float
        Window radius d in units of the reachable change (a_max T, alpha_max T).
    lengthscale, noise_var : float
        Start hyperparameters of the SE-ARD kernel (normalized window units).
    hyper_every, hyper_iters : int
        Hyperparameters by marginal likelihood: on the first window and then
        every ``hyper_every`` windows, ``hyper_iters`` quasi-Newton steps
        (``fit_many(optimize="bfgs")``)
        warm-started from the previous fit (in between the previous
        hyperparameters are reused).
    shared_kernel : bool
        False (the paper): one GP per model (J and each c_k), each with its
        own hyperparameters. True: the models share one kernel, so one
        Cholesky serves them all (faster, see bench/RESULTS.md).
    explore_prob : float
        Share of exploratory choices (a random likely-feasible candidate).
    revisit_explore_prob : float
        Share of exploratory choices at a node that already has children
        (the search came back to it after a dead end).
    smooth_weight : float
        Weight of ``||z||^2`` in J (penalizes control changes: smoothness).
    heading_weight : float
        Weight (m) of ``1 - cos`` of the angle between the heading and the
        field's descent direction at the rollout's end (a unicycle must face
        where it goes); faded out within 0.5 m of the goal.
    length_weight : float
        Weight of the distance travelled along the rollout (and its braking)
        in J; below 1 it never slows straight progress, above 0 it makes
        turning on the spot cheaper than wide arcs (shorter paths).
    margin : float
        Extra clearance (m) demanded beyond ``epsilon`` and the between-samples margin.
    max_fails : int
        Failed extensions after which a node is no longer a valid parent.
    replan_backoff : float
        With a warm plan, seconds before its first constraint violation at
        which the kept prefix ends and the new tree is rooted.
    warm_share : float
        Share of the time budget given to the warm (partial) replan before
        falling back to a plan from the start.
    connect_dist, connect_gain : float
        Goal connection: from a new node whose cost-to-go is at most
        ``connect_dist`` (m) and at least ``connect_gain`` below that of the
        last node it was tried from, a closed-loop approach
        (:func:`stlplan.dynamics.steer_to`: turn toward the goal, drive, brake
        to rest inside the goal region) is rolled out and checked like any
        goal branch; when it holds, the plan ends with it (RRT's goal bias, as
        a steering attempt). ``connect_dist = 0`` turns it off.
    connect_constrained : bool
        Also connect under time-indexed constraints (other robots). Off: with
        it on, K-CBS timed out on 30-robot cross-halls that it solved in
        12-20 s without the connection (bench/RESULTS.md).
    warm_wait : float
        With a warm plan that violates a constraint, first try the same plan
        delayed: the robot waits at its start up to this many seconds (in
        steps of ``warm_wait_step``), the shortest delay that meets every
        constraint wins. Same path, later arrival; 0 turns it off.
    warm_wait_step : float
        Step of the delays tried (s, rounded to whole time steps).
    max_nodes : int
        Tree size at which the search gives up (``failed``).
    field_resolution : float or None
        Cell size of the cost-to-go grid (None: automatic).
    lead : bool
        Under time-indexed constraints (other robots), track a space-time
        lead (:mod:`stlplan.guide`): J gets ``lead_weight * ||p - lead(t)||``
        at the rollout's end, so the tree waits and yields where the lead
        does instead of finding that out by backtracking. Without
        constraints, or when no lead exists on the grid, J is unchanged.
    lead_weight : float
        Weight of the distance to the lead (> 1: being ahead of it costs more
        than the progress gained).
    lead_cell, lead_tau : float
        Cell size (m) and layer time (s) of the lead's grid.
    lead_hold : float
        Scale of the time the lead waits at the start for a robot at rest
        (its turn to the field's descent at ``omega_max`` plus half the time
        to reach ``v_max``); 0: the lead leaves at once.
    lead_min : int
        A lead is used only under at least this many time-indexed
        constraints. 1 (default): measured, 4 left a 30-robot cross-hall
        unsolved that 1 solves in 11 s (bench/RESULTS.md).
    lead_after : int
        The lead is built (from the root) once the tree has failed this many
        extensions: easy queries never pay for it.
    lead_lag, lead_rebuilds : float, int
        The search continues from a node more than ``lead_lag`` metres from
        its subtree's lead (at the node's time): a new lead is built from
        that node for its subtree, at most ``lead_rebuilds`` leads per plan
        (the first lead assumes a pace the robot may not keep; a lead from
        where the robot really is has the right timing).
    lead_shape, lead_slack : str, float
        ``"early"``: the lead advances as early as it can (each step of the
        walk back from the goal to the predecessor nearest it); ``"short"``:
        the lead with the fewest moves, arriving up to ``lead_slack`` s after
        the earliest arrival (it waits instead of pressing into a spot it
        must give up again). See :meth:`stlplan.guide.SpaceTimeLead.build`.
    lead_retreat : float
        A lead move may raise the cost-to-go by at most this many metres (a
        lead that does not back off, which a unicycle without reverse gear
        and with ``omega_max`` = 0.7 rad/s can follow); inf: any move. Falls
        back to an unrestricted lead where none exists within 10 s of its
        arrival.
    restart_time : float or None
        A plan from the start that has not succeeded after this many seconds
        starts over from a fresh tree (new seed); the last attempt takes what
        is left when that is under two attempts. None: one tree for the whole
        budget. (Randomized tree searches have heavy-tailed run times.)
    crowd_min, crowd : int, dict
        Calls under at least ``crowd_min`` time-indexed constraints (a late
        robot of prioritized planning among dozens of moving footprints) use
        these parameters with the ``crowd`` overrides. Default
        (``CROWD``): the short, non-retreating lead, lead weight 4, 3 s
        lookahead and restarts every 1.5 s. Measured (bench/RESULTS.md
        section 5): on the three hardest calls of a 50-robot cross-hall pass
        the share solved within 3 s went from 7/8, 0/8, 4/8 to 8/8, 8/8,
        5/8, and PPcBOT solved 2-3 of 10 such scenarios instead of none; a
        call with fewer constraints (every call of teams up to 20) is
        unchanged. ``{}`` turns it off. Plans made so say ``crowd: True`` in
        their stats.
    """

    n_samples: int = 10
    n_candidates: int = 128
    extend_time: float = 1.5
    lookahead_time: float = 2.0
    window_scale: float = 1.0
    lengthscale: float = 0.6
    noise_var: float = 1e-4
    hyper_every: int = 10
    hyper_iters: int = 3
    shared_kernel: bool = False
    explore_prob: float = 0.05
    revisit_explore_prob: float = 0.5
    smooth_weight: float = 0.02
    heading_weight: float = 0.5
    length_weight: float = 0.5
    margin: float = 0.01
    max_fails: int = 3
    replan_backoff: float = 3.0
    warm_share: float = 0.5
    connect_dist: float = 3.0
    connect_gain: float = 0.3
    connect_constrained: bool = False
    warm_wait: float = 5.0
    warm_wait_step: float = 0.2
    max_nodes: int = 20000
    field_resolution: float | None = None
    lead: bool = True
    lead_weight: float = 2.0
    lead_cell: float = 0.2
    lead_tau: float = 0.25
    lead_hold: float = 1.0
    lead_after: int = 0
    lead_min: int = 1
    lead_lag: float = 1.0
    lead_rebuilds: int = 30
    lead_shape: str = "early"
    lead_slack: float = 0.0
    lead_retreat: float = math.inf
    restart_time: float | None = None
    crowd_min: int = 20
    crowd: dict = dataclasses.field(default_factory=lambda: dict(CROWD))

    def __post_init__(self):
        if self.lead_shape not in ("early", "short"):
            raise ValueError(f"lead_shape must be 'early' or 'short', got {self.lead_shape!r}")
        if not self.lead_retreat >= 0.0:
            raise ValueError(f"lead_retreat must be >= 0, got {self.lead_retreat!r}")
        if self.restart_time is not None and not self.restart_time > 0.0:
            raise ValueError(f"restart_time must be > 0 or None, got {self.restart_time!r}")
        if not isinstance(self.crowd, dict):
            raise ValueError(f"crowd must be a dict of cBOT parameters, got {self.crowd!r}")
        fields = {f.name: f for f in dataclasses.fields(self)}
        for k, v in self.crowd.items():
            if k not in fields or k in ("crowd", "crowd_min"):
                raise ValueError(f"crowd: unknown cBOT parameter {k!r}")
            check_param("cbot", f"crowd.{k}", fields[k].type, v)


def _unit_points(n: int, seed: int, d: int = 2) -> np.ndarray:
    """n space-filling points in [0, 1)^d (scrambled Sobol, one scramble per seed)."""
    return scrambled_sobol(n, d, int(seed) % 4096)


class _Problem:
    """Everything fixed for one robot's query: geometry, field, limits, constraints."""

    def __init__(self, robot: Robot, scenario: Scenario, constraints: ConstraintSet, P: CBOTParams):
        robot = unicycle_stand_in(robot, scenario.dt)
        self.robot, self.sc, self.cons, self.P = robot, scenario, constraints, P
        self.lim: Unicycle = robot.dynamics
        self.world = World(scenario)
        self.dt = scenario.dt
        self.ext = max(1, int(round(P.extend_time / self.dt)))
        self.look = max(self.ext, int(round(P.lookahead_time / self.dt)))
        # positions are checked at samples; between two samples the footprint moves at most
        # v_max * dt (inf-norm), so half of that is the between-samples margin
        self.step_margin = 0.5 * self.lim.v_max * self.dt
        self.obs_need = scenario.epsilon + P.margin + self.step_margin
        # ... and a moving obstacle (World.dynamic_clearance's step) or another robot by its own speed
        v_cons = max((path_speed(c.t, c.xy) for c in constraints.items), default=0.0)
        # both footprints move between samples: this robot by at most v_max dt, the other by
        # its plan's fastest speed times dt (at least ours, as before plans are known)
        self._con_need = self.step_margin + 0.5 * max(self.lim.v_max, v_cons) * self.dt + P.margin
        self.field = CostToGo.for_robot(scenario, robot, margin=P.margin, resolution=P.field_resolution)
        f = self.field  # the compiled objective's arguments that stay fixed for the call
        self._objective_args = ((_NO_FIELD, 0.0, 0.0, 1.0, 1, 1) if f.euclidean else
                                (f.field, float(f.x0), float(f.y0), float(f.h), int(f.nx), int(f.ny))) + (
            bool(f.euclidean), float(f.goal[0]), float(f.goal[1]), float(self.lim.a_max), float(P.length_weight),
            float(P.heading_weight), float(P.smooth_weight))
        self.half = np.array([self.lim.a_max, self.lim.alpha_max]) * self.ext * self.dt * P.window_scale
        self.cap = 5.0  # clearances above this are all "far": the GPs see them clipped
        self.lead = None  # a SpaceTimeLead while a tree is grown under constraints

    # ---------------------------------------------------------------- evaluation
    def static_clear(self, X: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Clearance (bounds, obstacles, moving obstacles) of rollouts X (B,S,5) at times t (S,) -> (B,S)."""
        B, S = X.shape[:2]
        P = X[..., :2].reshape(-1, 2)
        tt = np.broadcast_to(t, (B, S)).reshape(-1) if self.world.dynamic else None
        return self.world.clearance(P, self.robot.shape, self.robot.size, tt, cap=self.cap,
                                    step=self.dt).reshape(B, S)

    def con_clear(self, X: np.ndarray, t: np.ndarray) -> np.ndarray | None:
        if not self.cons.items:
            return None
        return self.cons.clearance_grid(X[..., :2], t, self.robot.shape, self.robot.size, dt=self.dt)

    def con_need(self) -> float:
        """Clearance a sample needs to the constraints (set in ``__init__``)."""
        return self._con_need

    def objective(self, X: np.ndarray) -> np.ndarray:
        """cBOT's J of rollouts X (B, S, 5) without the smoothness term: cost-to-go of the braking
        point, heading against the field's descent there, and distance travelled."""
        P = self.P
        end = X[:, -1]
        D, desc = self.field.value_and_heading(self.stop_point(end))
        # a unicycle must face where it goes: penalize heading away from the field's descent
        mis = 1.0 - np.cos(end[:, 2] - desc)
        # distance travelled (rollout plus braking): progress that is not toward the goal costs
        dxy = np.diff(X[..., :2], axis=1)
        L = np.sum(np.hypot(dxy[..., 0], dxy[..., 1]), axis=1) + end[:, 3] ** 2 / (2.0 * self.lim.a_max)
        return D + P.length_weight * L + P.heading_weight * mis * np.minimum(D / 0.5, 1.0)

    def window_objective(self, X: np.ndarray, Z: np.ndarray, t_end: float) -> np.ndarray:
        """J of window samples: :meth:`objective`, the smoothness of their window coordinates Z (B, 2)
        and, with a lead, the distance of their end to the lead's point at ``t_end``; compiled
        (:mod:`stlplan.kernels.objective`; the numpy form is :meth:`window_objective_reference`)."""
        lw, g = (self.P.lead_weight, self.lead.at(t_end)) if self.lead is not None else (0.0, (0.0, 0.0))
        return kernels.window_objective(np.ascontiguousarray(X), np.ascontiguousarray(Z, dtype=float),
                                     *self._objective_args, float(lw), float(g[0]), float(g[1]))

    def window_objective_reference(self, X: np.ndarray, Z: np.ndarray, t_end: float) -> np.ndarray:
        """:meth:`window_objective` in numpy."""
        P = self.P
        end = X[:, -1]
        J = self.objective(X) + P.smooth_weight * np.sum(Z * Z, axis=1)
        if self.lead is not None:
            g = self.lead.at(t_end)
            J = J + P.lead_weight * np.hypot(end[:, 0] - g[0], end[:, 1] - g[1])
        return J

    def stop_point(self, S: np.ndarray) -> np.ndarray:
        """Where a robot in states S (...,5) comes to rest braking at a_max along its heading."""
        v = S[..., 3]
        d = v * v / (2.0 * self.lim.a_max)
        return S[..., :2] + d[..., None] * np.stack([np.cos(S[..., 2]), np.sin(S[..., 2])], axis=-1)

    def brake(self, S: np.ndarray) -> np.ndarray:
        """Rollout braking to rest from state S (5,) -> (k+1, 5)."""
        steps = int(math.ceil(max(S[3] / self.lim.a_max, abs(S[4]) / self.lim.alpha_max) / self.dt - 1e-9)) + 1
        return rollout_commands(S, np.zeros((1, 2)), steps, self.dt, self.lim)[0]

    def parked_ok(self, p: np.ndarray, t0: float) -> bool:
        """Resting at p from t0 on stays clear of constraints and moving obstacles."""
        ts = [np.array([t0])]
        for c in self.cons.items:
            if c.t_e >= t0:
                ts.append(c.t[(c.t >= t0) & (c.t <= c.t_e)])
                ts.append(np.array([max(t0, c.t_s), min(c.t_e, max(t0, c.t[-1])) if math.isfinite(c.t_e) else max(t0, c.t[-1])]))
        if self.world.dynamic:
            # a moving obstacle may sweep over the spot between its waypoints: check every dt
            # until its last waypoint (it rests there after), with its between-samples margin
            t_end = max(float(ob.times[-1]) for ob in self.world.dynamic)
            if t_end > t0:
                ts.append(np.arange(t0, t_end + self.dt, self.dt))
                ts.append(np.asarray([float(x) for ob in self.world.dynamic for x in ob.times if x >= t0]))
        t = np.unique(np.concatenate(ts))
        P = np.broadcast_to(p, (len(t), 2))
        if self.world.dynamic:
            c = self.world.dynamic_clearance(P, t, self.robot.shape, self.robot.size, self.dt)
            if np.min(c) <= self.obs_need:
                return False
        if self.cons.items:
            if np.min(self.cons.clearance(P, t, self.robot.shape, self.robot.size)) <= self.con_need():
                return False
        return True


class _Tree:
    def __init__(self, S0: np.ndarray, k0: int):
        self.S = [S0]
        self.k = [k0]  # time step index
        self.parent = [-1]
        self.seg = [None]  # states from parent (exclusive) to node (inclusive), (ext, 5)
        self.fails = [0]
        self.children = [0]

    def add(self, S, k, parent, seg):
        self.children[parent] += 1
        self.children.append(0)
        self.S.append(S)
        self.k.append(k)
        self.parent.append(parent)
        self.seg.append(seg)
        self.fails.append(0)
        return len(self.S) - 1

    def __len__(self):
        return len(self.S)

    def path_states(self, i: int) -> np.ndarray:
        segs = []
        while i > 0:
            segs.append(self.seg[i])
            i = self.parent[i]
        segs.append(self.S[0][None])
        return np.concatenate(segs[::-1], axis=0)


@register("cbot", params=CBOTParams, summary="cBOT: constrained Bayesian-optimization tree search (one robot)")
class CBOTPlanner(LowLevelPlanner):
    """cBOT: constrained Bayesian-optimization tree search (one robot)."""

    def plan(self, robot: Robot, scenario: Scenario, constraints: ConstraintSet | None = None, *,
             seed: int = 0, deadline: Deadline | float | None = None,
             warm: LowLevelPlan | None = None) -> LowLevelPlan:
        """Plan one robot under time-indexed ``constraints``; see the module docstring.

        ``warm``: a previous plan of this robot (a multi-robot planner's replan
        after adding a constraint). If it still meets every constraint it is
        returned as it is; otherwise the same plan started later (waiting at
        rest at the start, the shortest delay up to ``warm_wait`` seconds that
        meets every constraint: same path, later arrival); otherwise its
        prefix up to ``replan_backoff`` seconds before the first violation is
        kept and the tree is rooted there (a share ``warm_share`` of the time
        budget), falling back to a plan from the start.
        """
        if not isinstance(deadline, Deadline):
            deadline = Deadline(deadline)
        cons = constraints or ConstraintSet()
        if self.params.crowd and len(cons.items) >= self.params.crowd_min:
            lp = self._crowded().plan(robot, scenario, cons, seed=seed, deadline=deadline, warm=warm)
            lp.stats["crowd"] = True
            return lp
        with single_threaded_blas():
            if warm is not None and warm:
                pb = _Problem(robot, scenario, cons, self.params)
                kr = self._warm_root(pb, warm)
                if kr is None:
                    st = dict(warm.stats)
                    st.update({"samples": 0, "expansions": 0, "tree_nodes": 0, "warm": "kept"})
                    st.pop("delay_s", None)  # kept as it is now (it may have been a delayed plan before)
                    return LowLevelPlan(Status.SOLVED, warm.t, warm.states, stats=st)
                m = self._warm_delay(pb, warm)
                if m is not None:
                    st = dict(warm.stats)
                    st.update({"samples": 0, "expansions": 0, "tree_nodes": 0, "delay_s": m * pb.dt,
                               "warm": f"delayed by {m * pb.dt:.1f} s"})
                    states = np.concatenate([np.repeat(warm.states[:1], m, axis=0), warm.states])
                    return LowLevelPlan(Status.SOLVED, pb.dt * np.arange(len(states)), states, stats=st)
                lp = self._plan(robot, scenario, cons, seed, deadline.sub(self.params.warm_share * deadline.remaining()),
                                prefix=warm.states[:kr + 1], pb=pb)
                if lp or deadline.expired():
                    lp.stats["warm"] = f"replanned from t={kr * scenario.dt:.1f} s"
                    return lp
                back = lp.stats
                lp = self._plan(robot, scenario, cons, seed + 1, deadline, pb=pb)
                for k in ("samples", "expansions", "gp_fits", "failures"):
                    lp.stats[k] = lp.stats.get(k, 0) + back.get(k, 0)
                lp.stats["warm"] = "fell back to a full plan"
                return lp
            if not self.params.restart_time:
                return self._plan(robot, scenario, cons, seed, deadline)
            return self._plan_restarts(robot, scenario, cons, seed, deadline)

    def _plan_restarts(self, robot, scenario, cons, seed, deadline) -> LowLevelPlan:
        """Fresh trees (new seeds) every ``restart_time`` seconds; the last takes what is left when that is
        under two attempts' worth."""
        T = self.params.restart_time
        total: dict = {}
        k = 0
        pb = _Problem(robot, scenario, cons, self.params)
        while True:
            last = deadline.remaining() <= 2.0 * T
            lp = self._plan(robot, scenario, cons, seed + 7919 * k, deadline if last else deadline.sub(T), pb=pb)
            for key in ("samples", "expansions", "gp_fits", "failures", "leads"):
                total[key] = total.get(key, 0) + lp.stats.get(key, 0)
            if lp or last or deadline.expired() or lp.message.startswith("start blocked"):
                lp.stats.update(total)
                lp.stats["attempts"] = k + 1
                return lp
            k += 1

    def _crowded(self) -> "CBOTPlanner":
        """This planner with the ``crowd`` overrides (built once)."""
        c = self.__dict__.get("_crowd_planner")
        if c is None:
            c = self._crowd_planner = CBOTPlanner(dataclasses.replace(self.params, crowd={}, **self.params.crowd))
        return c

    def _warm_root(self, pb: "_Problem", warm: LowLevelPlan) -> int | None:
        """None when ``warm`` meets every constraint, else the step to replan from."""
        r = pb.robot
        k0 = int(math.ceil(r.start_time / pb.dt - 1e-9))
        bad = np.empty(0, int)
        if pb.cons.items:
            cc = pb.cons.clearance(warm.xy, warm.t, r.shape, r.size)
            bad = np.flatnonzero(cc <= pb.con_need())
        if len(bad) == 0 and pb.parked_ok(warm.xy[-1], warm.t[-1]):
            return None
        kv = int(bad[0]) if len(bad) else len(warm.t) - 1
        back = int(round(self.params.replan_backoff / pb.dt))
        return max(k0, kv - back)

    def _warm_delay(self, pb: "_Problem", warm: LowLevelPlan) -> int | None:
        """The fewest steps m (multiples of ``warm_wait_step``, up to ``warm_wait``) such that
        ``warm`` started m steps later (waiting at rest at its start) meets every constraint."""
        P, dt = self.params, pb.dt
        step = max(1, int(round(P.warm_wait_step / dt)))
        L = len(warm.t)
        top = min(int(math.floor(P.warm_wait / dt + 1e-9)), int(math.floor(pb.sc.horizon / dt + 1e-9)) - L + 1)
        if top < step or not pb.cons.items or abs(warm.states[0, 3]) > 1e-12 or abs(warm.states[0, 4]) > 1e-12:
            return None
        if pb.cons.reach:  # a reach-by deadline may not survive the delay: replan instead
            return None
        ms = np.arange(step, top + 1, step)
        S = L + int(ms[-1])
        # candidate b: m_b copies of the start, the plan, then resting at its goal up to S samples
        idx = np.clip(np.arange(S)[None, :] - ms[:, None], 0, L - 1)
        X = warm.states[idx]
        t = dt * np.arange(S)
        ok = np.min(pb.con_clear(X, t), axis=1) > pb.con_need()
        if pb.world.dynamic:
            ok &= np.min(pb.static_clear(X, t), axis=1) > pb.obs_need
        for b in np.flatnonzero(ok):
            if pb.parked_ok(warm.xy[-1], t[L + int(ms[b]) - 1]):
                return int(ms[b])
        return None

    def _plan(self, robot, scenario, cons, seed, deadline, prefix=None, pb=None) -> LowLevelPlan:
        P: CBOTParams = self.params
        rng = np.random.default_rng(seed)
        pb = pb if pb is not None else _Problem(robot, scenario, cons, P)
        dt, ext, look = pb.dt, pb.ext, pb.look
        lim = pb.lim
        horizon_k = int(math.floor(scenario.horizon / dt + 1e-9))
        k0 = int(math.ceil(robot.start_time / dt - 1e-9))
        S0 = np.array([robot.start[0], robot.start[1], robot.start[2], 0.0, 0.0])
        stats = {"samples": 0, "expansions": 0, "gp_fits": 0, "failures": 0, "tree_nodes": 1}

        def done(status, msg="", states=None):
            stats["tree_nodes"] = len(tree)
            stats["time_s"] = deadline.elapsed()
            if states is None:
                return LowLevelPlan(status, stats=stats, message=msg)
            t = dt * np.arange(len(states))
            return LowLevelPlan(status, t, states, stats=stats, message=msg)

        if prefix is None:
            # the robot holds its start until start_time: that stretch must be clear too
            prefix = np.broadcast_to(S0, (k0 + 1, 5)).copy()
            tree = _Tree(S0, k0)
            if k0 > 0:
                th = dt * np.arange(k0 + 1)
                if np.min(pb.static_clear(prefix[None], th)) <= pb.obs_need - pb.step_margin:
                    return done(Status.FAILED, "start blocked before start_time")
                cc = pb.con_clear(prefix[None], th)
                if cc is not None and np.min(cc) <= pb.con_need():
                    return done(Status.FAILED, "start blocked by a constraint before start_time")
        else:
            tree = _Tree(prefix[-1].copy(), len(prefix) - 1)
        kroot = len(prefix) - 1
        pb.lead = None
        leads = {}  # node -> the lead its subtree tracks (children inherit their parent's)
        use_lead = P.lead and len(cons.items) >= max(1, P.lead_min)

        def lead_from(i: int):
            """A lead from node i (its position, time and, at rest, its turn)."""
            S = tree.S[i]
            _, desc = pb.field.value_and_heading(S[None, :2])
            turn = abs(math.remainder(float(desc[0]) - S[2], 2.0 * math.pi))
            # a robot at rest turns on the spot first, then speeds up (half the time to v_max is lost)
            hold = (turn / lim.omega_max + 0.5 * lim.v_max / lim.a_max) if S[3] < 0.05 else 0.0
            stats["leads"] = stats.get("leads", 0) + 1
            return SpaceTimeLead.build(scenario, robot, cons, S[:2], dt * tree.k[i], field=pb.field,
                                       need=pb.con_need(), v_max=lim.v_max, margin=P.margin, h=P.lead_cell,
                                       tau=P.lead_tau, hold=hold * P.lead_hold,
                                       shape=P.lead_shape, slack=P.lead_slack, retreat=P.lead_retreat)

        def lead_of(i: int):
            """The lead node i tracks: its subtree's, or a new one from i when i lags behind it."""
            j = i
            while j not in leads:
                j = tree.parent[j]
            L = leads[j]
            if (L is not None and j != i and stats.get("leads", 0) < P.lead_rebuilds
                    and np.hypot(*(tree.S[i][:2] - L.at(dt * tree.k[i]))) > P.lead_lag):
                L = leads[i] = lead_from(i)
            return L

        lead_on = False  # the lead is built once the tree has failed lead_after extensions

        Ubase = _unit_points(P.n_samples, seed)
        Ucand = _unit_points(P.n_candidates, seed + 1)
        vlo = np.array([lim.v_min, -lim.omega_max])
        vhi = np.array([lim.v_max, lim.omega_max])
        tk_look = dt * np.arange(look + 1)
        theta = [np.log(np.r_[P.lengthscale, P.lengthscale, 1.0, P.noise_var])]  # per GP model
        it = 0
        cur = 0

        def branch_ok(i: int, br: np.ndarray):
            """``br`` (states from node i to rest in the goal region) is collision-free and parks for good."""
            end = br[-1, :2]
            if np.max(np.abs(end - robot.goal_xy)) > scenario.goal_radius - 1e-6:
                return None
            kk = tree.k[i] + len(br) - 1
            if kk > horizon_k:
                return None
            tb = dt * (tree.k[i] + np.arange(len(br)))
            if np.min(pb.static_clear(br[None], tb)) <= pb.obs_need:
                return None
            cc = pb.con_clear(br[None], tb)
            if cc is not None and np.min(cc) <= pb.con_need():
                return None
            if not pb.parked_ok(end, tb[-1]):
                return None
            return br

        def goal_reached(i: int):
            S = tree.S[i]
            if np.max(np.abs(pb.stop_point(S) - robot.goal_xy)) > scenario.goal_radius + 0.5 * lim.v_max * dt + 0.2:
                return None  # braking cannot end inside the goal region: skip the rollout
            return branch_ok(i, pb.brake(S))

        last_try = [math.inf]  # cost-to-go of the node the last connection was tried from

        def connect(i: int):
            """Steer from node i to the goal along the field (:func:`steer_to`) when it is close enough."""
            if P.connect_dist <= 0 or (cons.items and not P.connect_constrained):
                return None
            S = tree.S[i]
            D = pb.field.descent(float(S[0]), float(S[1]))[0]
            if D > P.connect_dist or D > last_try[0] - P.connect_gain:
                return None
            last_try[0] = D
            stats["connects"] = stats.get("connects", 0) + 1
            steps = int((2.0 * D / lim.v_max + math.pi / lim.omega_max + 2.0 * lim.v_max / lim.a_max + 2.0) / dt)
            br = steer_to(S, robot.goal_xy, dt, lim, 0.9 * scenario.goal_radius, steps, guide=pb.field.descent)
            if br is None:
                return None
            br = branch_ok(i, br)
            if br is not None:
                stats["connected"] = stats.get("connected", 0) + 1
            return br

        if (br := goal_reached(0)) is not None or (br := connect(0)) is not None:
            return done(Status.SOLVED, states=np.concatenate([prefix, br[1:]]))

        while True:
            if deadline.expired():
                return done(Status.TIMEOUT, "time limit reached")
            if len(tree) >= P.max_nodes:
                return done(Status.FAILED, f"tree reached max_nodes={P.max_nodes}")
            it += 1
            S = tree.S[cur]
            kc = tree.k[cur]
            if use_lead and not lead_on and stats["failures"] >= P.lead_after:
                lead_on = True
                leads[0] = lead_from(0)
                stats["lead_arrival"] = leads[0].arrival if leads[0] is not None else None
            if lead_on:
                pb.lead = lead_of(cur)
            if kc + ext > horizon_k:
                tree.fails[cur] = P.max_fails
                cur = self._random_parent(tree, rng, horizon_k - ext, P.max_fails)
                if cur < 0:
                    return done(Status.FAILED, "no node left that can be extended within the horizon")
                continue
            # 1. window (eq. 8) intersected with the velocity limits, and samples in it; the GP sees
            #    coordinates z in [-1, 1]^2 of the window's bounding box
            ubar = S[3:5]
            lo = np.maximum(vlo, ubar - pb.half)
            hi = np.minimum(vhi, ubar + pb.half)
            span = np.maximum(hi - lo, 1e-9)
            shift = rng.random(2)

            def window(U):
                cmd = lo + ((U + shift) % 1.0) * span
                inside = np.sum(((cmd - ubar) / pb.half) ** 2, axis=1) <= 1.0 + 1e-9
                return cmd[inside]

            cmd = np.vstack([ubar[None], window(Ubase)])
            Z = 2.0 * (cmd - lo) / span - 1.0
            X = rollout_commands(S, cmd, look, dt, lim)
            stats["samples"] += len(Z)
            tk = dt * kc + tk_look
            J, C = self._evaluate(pb, X, tk, Z)
            # 2. GP models (one for J, one per constraint) and CEI on the dense set
            Y = np.column_stack([J, C])
            # hyperparameters: a few warm-started BFGS steps on the marginal likelihood on the first
            # window and every hyper_every windows after it
            opt = "bfgs" if (P.hyper_every > 0 and it % P.hyper_every == 1) else None
            cmd_all = np.vstack([cmd, window(Ucand)])
            Zall = 2.0 * (cmd_all - lo) / span - 1.0
            # one GP per model (J and each c_k), or with shared_kernel one Cholesky for all
            if len(theta) < Y.shape[1]:
                theta = theta + [theta[0].copy() for _ in range(Y.shape[1] - len(theta))]
            mu, sd, th = fit_many(Z, Y, Zall, np.array(theta[:Y.shape[1]]), optimize=opt, max_iter=P.hyper_iters,
                                  share_hyperparameters=P.shared_kernel)
            theta[:Y.shape[1]] = list(th)
            stats["gp_fits"] += 1 if P.shared_kernel else Y.shape[1]
            best = best_feasible(J, C)
            acq = constrained_ei(mu[:, 0], sd[:, 0], mu[:, 1:], sd[:, 1:], best)
            pick = int(np.argmax(acq))
            # 3. roll out the chosen control; keep it when it is truly feasible and no worse than the
            #    incumbent (the best feasible sample), otherwise take the incumbent: the GP proposes,
            #    the rollout decides
            # a node searched from again (after a failure elsewhere) explores more: the greedy
            # choice from it already led into a dead end once
            explore = rng.random() < (P.revisit_explore_prob if tree.children[cur] else P.explore_prob)
            if explore:
                pof = probability_of_feasibility(mu[:, 1:], sd[:, 1:])
                okc = np.flatnonzero(pof > 0.5)
                pick = int(rng.choice(okc)) if len(okc) else int(np.argmax(acq))
            if pick < len(Z):
                Xs, Js, Cs = X[pick], J[pick], C[pick]
            else:
                Xs = rollout_commands(S, cmd_all[pick][None], look, dt, lim)
                Js, Cs = self._evaluate(pb, Xs, tk, Zall[pick][None])
                Xs, Js, Cs = Xs[0], Js[0], Cs[0]
                stats["samples"] += 1
            feas = np.flatnonzero(np.all(C <= 0, axis=1))
            if not np.all(Cs <= 0) or (not explore and len(feas) and Js > J[feas].min()):
                if len(feas):
                    j = int(feas[np.argmin(J[feas])])
                    Xs = X[j]
            seg = Xs[1:ext + 1]
            tseg = tk[1:ext + 1]
            ok = np.min(pb.static_clear(seg[None], tseg)) > pb.obs_need
            if ok:
                cc = pb.con_clear(seg[None], tseg)
                ok = cc is None or np.min(cc) > pb.con_need()
            if not ok:
                stats["failures"] += 1
                tree.fails[cur] += 1
                cur = self._random_parent(tree, rng, horizon_k - ext, P.max_fails)
                if cur < 0:
                    return done(Status.FAILED, "every node of the tree failed")
                continue
            new = tree.add(seg[-1].copy(), kc + ext, cur, seg.copy())
            stats["expansions"] += 1
            br = goal_reached(new)
            if br is None:
                br = connect(new)
            if br is not None:
                path = tree.path_states(new)
                return done(Status.SOLVED, states=np.concatenate([prefix[:kroot], path, br[1:]]))
            cur = new

    @staticmethod
    def _evaluate(pb: _Problem, X: np.ndarray, tk: np.ndarray, Z: np.ndarray):
        """Objective (B,) and constraint margins (B, K) of rollouts X (B, S, 5)."""
        P = pb.P
        J = pb.window_objective(X, Z, tk[-1])
        cs = np.min(pb.static_clear(X[:, 1:], tk[1:]), axis=1)
        C = [pb.obs_need - cs]
        cc = pb.con_clear(X[:, 1:], tk[1:])
        if cc is not None:
            C.append(pb.con_need() - np.minimum(np.min(cc, axis=1), pb.cap))
        return J, np.column_stack(C)

    @staticmethod
    def _random_parent(tree: _Tree, rng, max_k: int, max_fails: int = 3) -> int:
        return random_valid_node(tree.fails, tree.k, rng, max_k, max_fails)


def random_valid_node(fails, ks, rng, max_k: int, max_fails: int = 3) -> int:
    """A random valid node (fewer than ``max_fails`` failures, step <= ``max_k``): a time step
    drawn uniformly among those the valid nodes occupy, then a node at that step; -1 if none.
    Stratifying by time keeps early nodes (few, but where a detour around a time-indexed
    constraint must start) as likely as late ones."""
    fails = np.asarray(fails)
    ks = np.asarray(ks)
    ok = fails < max_fails
    ok[0] = fails[0] < 10 * max_fails  # the root is the last resort: it gets more tries
    valid = np.flatnonzero(ok & (ks <= max_k))
    if len(valid) == 0:
        return -1
    steps = np.unique(ks[valid])
    k = steps[rng.integers(len(steps))]
    at = valid[ks[valid] == k]
    return int(at[rng.integers(len(at))])
