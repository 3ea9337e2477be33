"""cBOT's tree search (the paper's Algorithm 1) and the query it runs on.

:class:`CBOTQuery` is everything fixed for one robot's call: the robot's
planning space (:class:`~stlplan.planners.space.RobotSpace`: the world, the
constraints, the sampled checks), the cost-to-go field, the objective J of a
window's samples and the window's size. :class:`TreeSearch` grows one tree
on it (see :mod:`stlplan.planners.cbot` for the algorithm); the planner
(:class:`~stlplan.planners.cbot.CBOTPlanner`) decides which trees to grow
(warm replans, restarts). The joint search of a meta-robot
(:mod:`stlplan.planners.cbot_group`) builds one query per member.
"""

from __future__ import annotations

import math

import numpy as np

from .. import kernels
from ..constraints import ConstraintSet
from ..costtogo import CostToGo
from ..gp import best_feasible, fit_many, models_cei, models_pof
from ..guide import SpaceTimeLead
from ..model import Robot, Scenario
from ..qmc import scrambled_sobol
from ..result import Status
from .plans import Deadline, LowLevelPlan, derive_seed
from .cbot_params import CBOTParams
from .space import RobotSpace

__all__ = ["CBOTQuery", "TreeSearch", "window_points", "random_valid_node"]

_NO_FIELD = np.zeros((2, 2))  # the kernel's grid argument where the cost-to-go is the straight distance


def window_points(n: int, seed: int, d: int = 2) -> np.ndarray:
    """n space-filling points in [0, 1)^d (scrambled Sobol, one scramble per seed)."""
    return scrambled_sobol(n, d, int(seed) % 4096)


class CBOTQuery:
    """Everything fixed for one robot's query: its space, the cost-to-go field, the objective, the window.

    ``space`` is the robot's :class:`~stlplan.planners.space.RobotSpace` with
    cBOT's ``margin``; the sampled checks (:meth:`static_clear`,
    :meth:`con_clear`, :attr:`obs_need`, :attr:`con_need`) are the space's.

    A single integrator (:attr:`integrator`) is planned in its own control
    space: its window is its whole velocity ball (it can change velocity at
    once, so eq. 8's reachable set is all of it; window coordinates ``z =
    u / v_max``), its rollouts are straight lines, its braking point is where
    it is and J has no heading term (it need not face where it goes).
    """

    def __init__(self, robot: Robot, scenario: Scenario, constraints: ConstraintSet, P: CBOTParams):
        self.space = space = RobotSpace(robot, scenario, constraints, margin=P.search.margin)
        self.robot, self.sc, self.cons, self.P = space.robot, scenario, constraints, P
        self.lim = space.lim
        self.integrator, self.a_max = space.integrator, space.a_max
        self.heading_weight = 0.0 if self.integrator else P.objective.heading_weight
        self.world = space.world
        self.dt = scenario.dt
        self.ext = max(1, int(round(P.window.extend_time / self.dt)))
        self.look = max(self.ext, int(round(P.window.lookahead_time / self.dt)))
        self.step_margin = space.step_margin
        self.obs_need = space.obstacle_need
        self.con_need = space.constraint_need
        self.field = CostToGo.for_robot(scenario, self.robot, margin=P.search.margin,
                                        resolution=P.search.field_resolution)
        f, o = self.field, P.objective  # the compiled objective's arguments that stay fixed for the call
        self._objective_args = ((_NO_FIELD, 0.0, 0.0, 1.0, 1, 1) if f.euclidean else
                                (f.field, float(f.x0), float(f.y0), float(f.h), int(f.nx), int(f.ny))) + (
            bool(f.euclidean), float(f.goal[0]), float(f.goal[1]), float(self.a_max), float(o.length_weight),
            float(self.heading_weight), float(o.smooth_weight))
        if self.integrator:  # the window's half-widths: the whole velocity ball
            self.half = np.full(2, float(self.lim.v_max))
        else:
            self.half = np.array([self.lim.a_max, self.lim.alpha_max]) * self.ext * self.dt * P.window.scale
        self.cap = space.cap  # clearances above this are all "far": the GPs see them clipped
        self.lead = None  # a SpaceTimeLead while a tree is grown under constraints

    # ---------------------------------------------------------------- checks (the space's)
    def static_clear(self, X: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Clearance (bounds, obstacles, moving obstacles) of rollouts X (B,S,5) at times t (S,) -> (B,S)."""
        return self.space.sampled_clearance(X, t)

    def con_clear(self, X: np.ndarray, t: np.ndarray) -> np.ndarray | None:
        return self.space.sampled_constraint_clearance(X, t)

    def stop_point(self, S: np.ndarray) -> np.ndarray:
        return self.space.stop_point(S)

    def rollout(self, S: np.ndarray, cmd: np.ndarray, steps: int) -> np.ndarray:
        return self.space.rollout(S, cmd, steps)

    def brake(self, S: np.ndarray) -> np.ndarray:
        return self.space.brake(S)

    def parked_ok(self, p: np.ndarray, t0: float) -> bool:
        return self.space.parked_ok(p, t0)

    # ---------------------------------------------------------------- the objective
    def objective(self, X: np.ndarray) -> np.ndarray:
        """cBOT's J of rollouts X (B, S, 5) without the smoothness term: cost-to-go of the braking
        point, heading against the field's descent there, and distance travelled."""
        o = self.P.objective
        end = X[:, -1]
        D, desc = self.field.value_and_heading(self.stop_point(end))
        # a unicycle must face where it goes: penalize heading away from the field's descent
        mis = 1.0 - np.cos(end[:, 2] - desc)
        # distance travelled (rollout plus braking): progress that is not toward the goal costs
        dxy = np.diff(X[..., :2], axis=1)
        L = np.sum(np.hypot(dxy[..., 0], dxy[..., 1]), axis=1) + end[:, 3] ** 2 / (2.0 * self.a_max)
        return D + o.length_weight * L + self.heading_weight * mis * np.minimum(D / 0.5, 1.0)

    def window_objective(self, X: np.ndarray, Z: np.ndarray, t_end: float) -> np.ndarray:
        """J of window samples: :meth:`objective`, the smoothness of their window coordinates Z (B, 2)
        and, with a lead, the distance of their end to the lead's point at ``t_end``; compiled
        (:mod:`stlplan.kernels.objective`; the numpy form is :meth:`window_objective_reference`)."""
        lw, g = (self.P.lead.weight, self.lead.at(t_end)) if self.lead is not None else (0.0, (0.0, 0.0))
        return kernels.window_objective(np.ascontiguousarray(X), np.ascontiguousarray(Z, dtype=float),
                                        *self._objective_args, float(lw), float(g[0]), float(g[1]))

    def window_objective_reference(self, X: np.ndarray, Z: np.ndarray, t_end: float) -> np.ndarray:
        """:meth:`window_objective` in numpy."""
        P = self.P
        end = X[:, -1]
        J = self.objective(X) + P.objective.smooth_weight * np.sum(Z * Z, axis=1)
        if self.lead is not None:
            g = self.lead.at(t_end)
            J = J + P.lead.weight * np.hypot(end[:, 0] - g[0], end[:, 1] - g[1])
        return J

    def evaluate(self, X: np.ndarray, tk: np.ndarray, Z: np.ndarray):
        """Objective (B,) and constraint margins (B, K) of rollouts X (B, S, 5) at times tk (S,)."""
        J = self.window_objective(X, Z, tk[-1])
        cs = np.min(self.static_clear(X[:, 1:], tk[1:]), axis=1)
        C = [self.obs_need - cs]
        cc = self.con_clear(X[:, 1:], tk[1:])
        if cc is not None:
            C.append(self.con_need - np.minimum(np.min(cc, axis=1), self.cap))
        return J, np.column_stack(C)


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


class TreeSearch:
    """One cBOT tree for ``robot`` on the query ``pb``, from its start (``prefix=None``: held until its
    start time) or from the last state of ``prefix`` (the kept part of a warm plan); :meth:`run` grows it
    until a plan is found, the tree dies, or ``deadline`` expires."""

    def __init__(self, P: CBOTParams, pb: CBOTQuery, robot: Robot, scenario: Scenario, cons: ConstraintSet,
                 seed: int, deadline: Deadline, prefix: np.ndarray | None = None):
        self.P, self.pb, self.robot, self.scenario, self.cons = P, pb, robot, scenario, cons
        self.seed, self.deadline = seed, deadline
        self.rng = np.random.default_rng(seed)
        self.dt, self.ext, self.look = pb.dt, pb.ext, pb.look
        self.lim = pb.lim
        self.integrator = pb.integrator
        # a single integrator's window is its whole velocity ball: a random choice at a fresh node would be
        # a random direction (a detour), so it explores only where the search came back after a dead end
        self.explore_prob = 0.0 if self.integrator else P.search.explore_prob
        self.horizon_k = int(math.floor(scenario.horizon / self.dt + 1e-9))
        self.k0 = int(math.ceil(robot.start_time / self.dt - 1e-9))
        self.S0 = np.array([robot.start[0], robot.start[1], robot.start[2], 0.0, 0.0])
        self.stats = {"samples": 0, "expansions": 0, "gp_fits": 0, "failures": 0, "tree_nodes": 1}
        self.prefix = prefix
        self.tree = None
        self.leads = {}  # node -> the lead its subtree tracks (children inherit their parent's)
        self.use_lead = P.lead.enabled and len(cons.items) >= max(1, P.lead.min_constraints)
        self.lead_on = False  # the lead is built once the tree has failed lead.after extensions
        self.last_try = math.inf  # cost-to-go of the node the last connection was tried from

    def done(self, status, msg="", states=None) -> LowLevelPlan:
        self.stats["tree_nodes"] = len(self.tree)
        self.stats["time_s"] = self.deadline.elapsed()
        if states is None:
            return LowLevelPlan(status, stats=self.stats, message=msg)
        t = self.dt * np.arange(len(states))
        return LowLevelPlan(status, t, states, stats=self.stats, message=msg)

    # ---------------------------------------------------------------- leads
    def lead_from(self, i: int):
        """A lead from node i (its position, time and, at rest, its turn)."""
        P, pb, lim, tree = self.P, self.pb, self.lim, self.tree
        S = tree.S[i]
        _, desc = pb.field.value_and_heading(S[None, :2])
        turn = abs(math.remainder(float(desc[0]) - S[2], 2.0 * math.pi))
        # a robot at rest turns on the spot first, then speeds up (half the time to v_max is lost); a
        # single integrator does neither
        hold = (turn / lim.omega_max + 0.5 * lim.v_max / lim.a_max) if abs(S[3]) < 0.05 and not self.integrator \
            else 0.0
        self.stats["leads"] = self.stats.get("leads", 0) + 1
        L = P.lead
        return SpaceTimeLead.build(self.scenario, self.robot, self.cons, S[:2], self.dt * tree.k[i], field=pb.field,
                                   need=pb.con_need, v_max=lim.v_max, margin=P.search.margin, h=L.cell, tau=L.tau,
                                   hold=hold * L.hold, shape=L.shape, slack=L.slack, retreat=L.retreat)

    def lead_of(self, i: int):
        """The lead node i tracks: its subtree's, or a new one from i when i lags behind it."""
        tree, leads, L = self.tree, self.leads, self.P.lead
        j = i
        while j not in leads:
            j = tree.parent[j]
        lead = leads[j]
        if (lead is not None and j != i and self.stats.get("leads", 0) < L.rebuilds
                and np.hypot(*(tree.S[i][:2] - lead.at(self.dt * tree.k[i]))) > L.lag):
            lead = leads[i] = self.lead_from(i)
        return lead

    # ---------------------------------------------------------------- goal branches
    def branch_ok(self, i: int, br: np.ndarray, k: int | None = None):
        """``br`` (states from node i, or from step ``k`` when given, to rest in the goal region) is
        collision-free and parks for good."""
        pb, tree, robot, scenario = self.pb, self.tree, self.robot, self.scenario
        end = br[-1, :2]
        if np.max(np.abs(end - robot.goal_xy)) > scenario.goal_radius - 1e-6:
            return None
        k = tree.k[i] if k is None else k
        kk = k + len(br) - 1
        if kk > self.horizon_k:
            return None
        tb = self.dt * (k + np.arange(len(br)))
        if np.min(pb.static_clear(br[None], tb)) <= pb.obs_need:
            return None
        cc = pb.con_clear(br[None], tb)
        if cc is not None and np.min(cc) <= pb.con_need:
            return None
        if not pb.parked_ok(end, tb[-1]):
            return None
        return br

    def goal_reached(self, i: int):
        S = self.tree.S[i]
        pb = self.pb
        if np.max(np.abs(pb.stop_point(S) - self.robot.goal_xy)) > \
                self.scenario.goal_radius + 0.5 * self.lim.v_max * self.dt + 0.2:
            return None  # braking cannot end inside the goal region: skip the rollout
        return self.branch_ok(i, pb.brake(S))

    def goal_on_segment(self, seg: np.ndarray, kc: int):
        """A single integrator stops at once: the first sample j of an extension segment ``seg`` (from
        step ``kc``, exclusive) inside the goal region where it may stop and rest for good, with that
        stop (states from sample j to rest); None if there is none."""
        pb = self.pb
        d = np.max(np.abs(seg[:, :2] - self.robot.goal_xy), axis=1)
        for j in np.flatnonzero(d <= self.scenario.goal_radius - 1e-6):
            br = self.branch_ok(-1, pb.brake(seg[j]), k=kc + int(j) + 1)
            if br is not None:
                return int(j), br
        return None

    def connect(self, i: int):
        """Steer from node i to the goal along the field (:meth:`RobotSpace.steer
        <stlplan.planners.space.RobotSpace.steer>`) when it is close enough."""
        C, pb, lim = self.P.connect, self.pb, self.lim
        if C.dist <= 0 or (self.cons.items and not C.constrained):
            return None
        S = self.tree.S[i]
        D = pb.field.descent(float(S[0]), float(S[1]))[0]
        if D > C.dist or D > self.last_try - C.gain:
            return None
        self.last_try = D
        self.stats["connects"] = self.stats.get("connects", 0) + 1
        if self.integrator:
            steps = int((2.0 * D / lim.v_max + 2.0) / self.dt)
        else:
            steps = int((2.0 * D / lim.v_max + math.pi / lim.omega_max + 2.0 * lim.v_max / lim.a_max + 2.0) / self.dt)
        br = pb.space.steer(S, self.robot.goal_xy, 0.9 * self.scenario.goal_radius, steps, guide=pb.field.descent)
        if br is None:
            return None
        br = self.branch_ok(i, br)
        if br is not None:
            self.stats["connected"] = self.stats.get("connected", 0) + 1
        return br

    # ---------------------------------------------------------------- the search
    def _root(self):
        """The tree's root and the states before it, or a failed plan (the start is blocked)."""
        pb, k0, S0, dt = self.pb, self.k0, self.S0, self.dt
        if self.prefix is None:
            # the robot holds its start until start_time: that stretch must be clear too
            self.prefix = np.broadcast_to(S0, (k0 + 1, 5)).copy()
            self.tree = _Tree(S0, k0)
            if k0 > 0:
                th = dt * np.arange(k0 + 1)
                if np.min(pb.static_clear(self.prefix[None], th)) <= pb.obs_need - pb.step_margin:
                    return self.done(Status.FAILED, "start blocked before start_time")
                cc = pb.con_clear(self.prefix[None], th)
                if cc is not None and np.min(cc) <= pb.con_need:
                    return self.done(Status.FAILED, "start blocked by a constraint before start_time")
        else:
            self.tree = _Tree(self.prefix[-1].copy(), len(self.prefix) - 1)
        return None

    def velocity_window(self, S: np.ndarray, Ubase: np.ndarray, Ucand: np.ndarray, shift: np.ndarray):
        """A single integrator's window at state S: its velocity ball, window coordinates ``z = u / v_max``
        (the unit disc, or the square under an inf-norm limit). Samples: the current velocity, then the
        points ``Ubase`` (in [0, 1)^2, shifted by ``shift`` modulo 1, mapped onto the ball); candidates: the
        samples, rest and ``Ucand`` likewise. Returns the samples' velocities and coordinates, the
        candidates' and the coordinates of the smoothness term (half the change of velocity, in z)."""
        lim = self.lim
        v = float(S[3])
        zc = np.array([v * math.cos(S[2]), v * math.sin(S[2])]) / lim.v_max  # the current velocity

        def ball(U):
            V = (U + shift) % 1.0
            if lim.norm == "inf":
                return 2.0 * V - 1.0
            r, a = np.sqrt(V[:, 0]), 2.0 * math.pi * V[:, 1]
            return np.column_stack([r * np.cos(a), r * np.sin(a)])

        Z = np.vstack([zc[None], ball(Ubase)])
        Zall = np.vstack([Z, np.zeros((1, 2)), ball(Ucand)])
        return lim.v_max * Z, Z, lim.v_max * Zall, Zall, 0.5 * (Z - zc), 0.5 * (Zall - zc)

    def hold_moves(self, ubar: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """``window.hold``'s samples of a unicycle's window: the command towards rest ``(0, 0)`` and, when
        ``v_min < 0``, towards full reverse ``(v_min, 0)``, each cut at the window's ellipse (eq. 8) and
        clipped to its box -> (1 or 2, 2)."""
        targets = [np.zeros(2)]
        if self.lim.v_min < 0:
            targets.append(np.array([self.lim.v_min, 0.0]))
        out = []
        for tgt in targets:
            d = tgt - ubar
            r = float(np.hypot(*(d / self.pb.half)))
            out.append(np.clip(ubar + (d / r if r > 1.0 else d), lo, hi))
        return np.array(out)

    def run(self) -> LowLevelPlan:
        P, pb, lim, rng = self.P, self.pb, self.lim, self.rng
        blocked = self._root()
        if blocked is not None:
            return blocked
        tree, prefix, dt, ext, look = self.tree, self.prefix, self.dt, self.ext, self.look
        kroot = len(prefix) - 1
        pb.lead = None
        stats = self.stats
        Ubase = window_points(P.window.samples, derive_seed(self.seed, 1))
        Ucand = window_points(P.window.candidates, derive_seed(self.seed, 2))
        if not self.integrator:  # a unicycle's velocity limits
            vlo = np.array([lim.v_min, -lim.omega_max])
            vhi = np.array([lim.v_max, lim.omega_max])
        tk_look = dt * np.arange(look + 1)
        hold = P.window.hold and not self.integrator
        G = P.gp
        theta = [np.log(np.r_[G.lengthscale, G.lengthscale, 1.0, G.noise_var])]  # per GP model
        it = 0
        cur = 0
        max_fails, max_k = P.search.max_fails, self.horizon_k - ext

        if (br := self.goal_reached(0)) is not None or (br := self.connect(0)) is not None:
            return self.done(Status.SOLVED, states=np.concatenate([prefix, br[1:]]))

        while True:
            if self.deadline.expired():
                return self.done(Status.TIMEOUT, "time limit reached")
            if len(tree) >= P.search.max_nodes:
                return self.done(Status.FAILED, f"tree reached search.max_nodes={P.search.max_nodes}")
            it += 1
            S = tree.S[cur]
            kc = tree.k[cur]
            if self.use_lead and not self.lead_on and stats["failures"] >= P.lead.after:
                self.lead_on = True
                self.leads[0] = self.lead_from(0)
                stats["lead_arrival"] = self.leads[0].arrival if self.leads[0] is not None else None
            if self.lead_on:
                pb.lead = self.lead_of(cur)
            if kc + ext > self.horizon_k:
                tree.fails[cur] = max_fails
                cur = random_valid_node(tree.fails, tree.k, rng, max_k, max_fails)
                if cur < 0:
                    return self.done(Status.FAILED, "no node left that can be extended within the horizon")
                continue
            # 1. window (eq. 8) intersected with the velocity limits, and samples in it; the GP sees
            #    coordinates z in [-1, 1]^2 of the window's bounding box
            if self.integrator:
                cmd, Z, cmd_all, Zall, Zsm, Zsm_all = self.velocity_window(S, Ubase, Ucand, rng.random(2))
            else:
                ubar = S[3:5]
                lo = np.maximum(vlo, ubar - pb.half)
                hi = np.minimum(vhi, ubar + pb.half)
                span = np.maximum(hi - lo, 1e-9)
                shift = rng.random(2)

                def window(U):
                    cmd = lo + ((U + shift) % 1.0) * span
                    inside = np.sum(((cmd - ubar) / pb.half) ** 2, axis=1) <= 1.0 + 1e-9
                    return cmd[inside]

                cmd = np.vstack([ubar[None], window(Ubase)] + ([self.hold_moves(ubar, lo, hi)] if hold else []))
                Z = 2.0 * (cmd - lo) / span - 1.0
                cmd_all = np.vstack([cmd, window(Ucand)])
                Zall = 2.0 * (cmd_all - lo) / span - 1.0
                Zsm, Zsm_all = Z, Zall  # the smoothness term's coordinates
            X = pb.rollout(S, cmd, look)
            stats["samples"] += len(Z)
            tk = dt * kc + tk_look
            J, C = pb.evaluate(X, tk, Zsm)
            # 2. GP models (one for J, one per constraint) and CEI on the dense set
            Y = np.column_stack([J, C])
            # hyperparameters: a few warm-started BFGS steps on the marginal likelihood on the first
            # window and every gp.hyper_every windows after it
            opt = "bfgs" if (G.hyper_every > 0 and it % G.hyper_every == 1) else None
            # one GP per model (J and each c_k), or with gp.shared_kernel one Cholesky for all
            if len(theta) < Y.shape[1]:
                theta = theta + [theta[0].copy() for _ in range(Y.shape[1] - len(theta))]
            mu, sd, th = fit_many(Z, Y, Zall, np.array(theta[:Y.shape[1]]), optimize=opt, max_iter=G.hyper_iters,
                                  share_hyperparameters=G.shared_kernel)
            theta[:Y.shape[1]] = list(th)
            stats["gp_fits"] += 1 if G.shared_kernel else Y.shape[1]
            best = best_feasible(J, C)
            acq = models_cei(mu, sd, best)
            pick = int(np.argmax(acq))
            # 3. roll out the chosen control; keep it when it is truly feasible and no worse than the
            #    incumbent (the best feasible sample), otherwise take the incumbent: the GP proposes,
            #    the rollout decides. A node searched from again (after a failure elsewhere) explores
            #    more: the greedy choice from it already led into a dead end once
            explore = rng.random() < (P.search.revisit_explore_prob if tree.children[cur] else self.explore_prob)
            if explore:
                pof = models_pof(mu, sd)
                okc = np.flatnonzero(pof > 0.5)
                pick = int(rng.choice(okc)) if len(okc) else int(np.argmax(acq))
            if pick < len(Z):
                Xs, Js, Cs = X[pick], J[pick], C[pick]
            else:
                Xs = pb.rollout(S, cmd_all[pick][None], look)
                Js, Cs = pb.evaluate(Xs, tk, Zsm_all[pick][None])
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
                ok = cc is None or np.min(cc) > pb.con_need
            if not ok:
                stats["failures"] += 1
                tree.fails[cur] += 1
                cur = random_valid_node(tree.fails, tree.k, rng, max_k, max_fails)
                if cur < 0:
                    return self.done(Status.FAILED, "every node of the tree failed")
                continue
            new = tree.add(seg[-1].copy(), kc + ext, cur, seg.copy())
            stats["expansions"] += 1
            if self.integrator and (hit := self.goal_on_segment(seg, kc)) is not None:
                j, br = hit
                path = np.concatenate([tree.path_states(cur), seg[:j + 1]])
                return self.done(Status.SOLVED, states=np.concatenate([prefix[:kroot], path, br[1:]]))
            br = self.goal_reached(new)
            if br is None:
                br = self.connect(new)
            if br is not None:
                path = tree.path_states(new)
                return self.done(Status.SOLVED, states=np.concatenate([prefix[:kroot], path, br[1:]]))
            cur = new
