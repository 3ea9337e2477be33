"""Prioritized planning (PP) over a low-level planner, and the team machinery it shares with K-CBS.

PP (``ppcbot``, ``pprrt``; Erdmann & Lozano-Perez 1987, the baseline of Ma et
al. 2019): robots are planned one after another, each against every robot
planned before it as a moving obstacle (a
:class:`~stlplan.constraints.MovingFootprint` over that robot's whole plan,
``t_e = inf``: it keeps resting at its goal after arrival).

Order (``order``)
    ``"blocking"`` (default, :func:`priority_order`): robots whose starts
    lie on many other robots' shortest paths first, robots whose goals do
    last, ties by the longest lower-bound path
    (:func:`stlplan.geometry.shortest_path_length` from start to goal around
    the inflated obstacles) and by index; ``"length"``: by the lower bound
    alone. Straight-line distances instead when the time limit is under
    ``quick_order_below`` seconds.
Robots not planned yet
    A robot planned early knows nothing about the later ones, so it may drive
    over a later robot's start before that robot could move away. The rule
    here is adaptive ("only if needed"): at first later robots are ignored;
    when robot ``q`` fails to plan, ``q`` is *guarded* from then on: in every
    later attempt, robots planned before ``q`` must avoid ``q``'s start
    footprint during ``[0, q.start_time + start_guard]``. Guarding every robot
    from the start would over-constrain tight start formations (a robot
    could not leave its start without entering a neighbour's guard box).
Restarts
    When a robot fails: if it was not guarded yet, it becomes guarded and the
    same order is tried again; if it was, it moves to the front of the order
    (``promote``, once per robot); otherwise a new random order (seeded). At most
    ``max_restarts`` restarts, within the time limit. A restart replans only
    what it must (``reuse``, default on): a robot keeps its latest plan while
    that plan is still conflict-free against the robots now before it and
    clear of the guards, so a guard added for a robot late in the order
    costs the replans of the few robots that cross that start, not a whole
    new pass.

Shortening (large teams)
    After the first solution of a team of more than ``shorten_team``
    robots, :func:`shorten` replans the robots with the longest detours
    against all the others' plans for up to ``shorten_time`` seconds (K-CBS
    does the same with its own conflict test).

Result stats
    ``restarts``, ``low_level_calls``, ``low_level_failures``, ``samples``,
    ``expansions``, ``reused`` (plans kept by a restart), ``order`` (the
    final order), ``conflicts`` (conflicts the final check of a complete
    pass found; each ends that pass), and, as every multi-robot result
    carries them, ``ct_nodes = 0`` and ``merges = 0`` (PP has no constraint
    tree); the shortening pass's counters where it ran.

The same sequential routine (:func:`plan_in_order`) plans the meta-robots of
K-CBS (:func:`stlplan.planners.kcbs.plan_group`).

MA-STL ``spec``
    Parsed into low-level constraints by :mod:`stlplan.planners.spec`
    (:func:`~stlplan.planners.spec.spec_constraints`): reach-by deadlines and
    waypoints, avoided and kept regions, pairwise distance rules; every
    other conjunct is reported as "not enforced (monitored only)".
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from ..conflicts import detect_conflicts, rule_conflicts
from ..constraints import ConstraintSet, MovingFootprint
from ..geometry import World, shortest_path_length
from ..result import Result, Status, Trajectory
from ..model import Scenario
from .base import (Deadline, LowLevelPlan, LowLevelPlanner, Planner, make_planner, meets_reach, plan_with_visits,
                   register)
from .spec import spec_constraints

__all__ = ["PPParams", "PrioritizedPlanner", "Team", "plan_in_order", "still_valid", "trajectory_constraint",
           "rule_constraints", "start_guard_constraint", "derive_seed", "priority_order", "endpoint_blocking",
           "low_level_for", "shorten", "ShortenParams", "SHORTEN_LOW_LEVEL"]


# --------------------------------------------------------------------------- seeds
def derive_seed(*parts: int) -> int:
    """A deterministic 32-bit seed from integers (``SeedSequence``)."""
    return int(np.random.SeedSequence([int(p) & 0xFFFFFFFF for p in parts]).generate_state(1)[0])


# --------------------------------------------------------------------------- constraints from plans
def trajectory_constraint(scenario: Scenario, q: int, plan: LowLevelPlan, t_s: float = 0.0,
                          t_e: float = math.inf, margin: float | None = None) -> MovingFootprint:
    """Avoid robot ``q``'s footprint along its plan during ``[t_s, t_e]`` (margin ``2 epsilon``,
    or ``margin``: a spec's pairwise rule)."""
    r = scenario.robots[q]
    return MovingFootprint(r.name, np.asarray(plan.t, float), np.asarray(plan.xy, float).copy(), r.shape, r.size,
                           float(t_s), float(t_e), 2.0 * scenario.epsilon if margin is None else float(margin))


def rule_constraints(team: "Team", r: int, plans: dict) -> list[MovingFootprint]:
    """The spec's pairwise rules between robot ``r`` and the robots of ``plans``, as constraints on ``r``."""
    out = []
    for ru in team.spec.pairs:
        q = ru.j if ru.i == r else ru.i if ru.j == r else None
        if q is not None and q in plans:
            out.append(trajectory_constraint(team.scenario, q, plans[q], ru.t_s, ru.t_e, ru.margin))
    return out


def start_guard_constraint(scenario: Scenario, q: int, guard: float) -> MovingFootprint:
    """Avoid robot ``q`` resting at its start during ``[0, start_time + guard]``."""
    r = scenario.robots[q]
    return MovingFootprint(r.name, np.zeros(1), r.start_xy[None].copy(), r.shape, r.size, 0.0,
                           float(r.start_time + guard), 2.0 * scenario.epsilon)


# --------------------------------------------------------------------------- the team
class Team:
    """One solve's shared state: scenario, low-level planner, spec constraints, deadline, stats.

    Parameters
    ----------
    scenario : Scenario
    low : LowLevelPlanner (built from the name the multi-robot planner was given)
    deadline : Deadline of the whole solve
    call_time : seconds allowed per low-level call (capped by the deadline)
    """

    def __init__(self, scenario: Scenario, low: LowLevelPlanner, deadline: Deadline, call_time: float):
        if not isinstance(low, LowLevelPlanner):
            raise ValueError(f"{type(low).__name__} is not a low-level planner")
        self.scenario, self.low, self.deadline, self.call_time = scenario, low, deadline, call_time
        self.spec = spec_constraints(scenario)
        self.stats = {"low_level_calls": 0, "low_level_failures": 0, "samples": 0, "expansions": 0}
        self._low_no_wait = None  # the low level without waiting replans, built when first asked for

    def plan(self, r: int, cons, seed: int, warm: LowLevelPlan | None = None,
             call_time: float | None = None, wait: bool = True, counter: str = "low_level",
             low: LowLevelPlanner | None = None) -> LowLevelPlan:
        """Plan robot ``r`` under ``cons`` (MovingFootprints) plus its spec constraints.

        ``warm``: its current plan, which the low-level planner may reuse;
        ``call_time``: seconds for this call (default: the team's);
        ``wait=False``: a low level that can answer with the warm plan delayed
        (cBOT's ``warm_wait``) must not; ``counter``: the call counts as
        ``<counter>_calls`` / ``<counter>_failures`` (``"soft"``: an attempt
        with extra avoidance constraints that may fail; ``"shorten"``: the
        shortening pass; neither counts as a low-level failure); ``low``: a
        planner to use for this call instead of the team's (``wait`` is then
        the caller's business)."""
        sc = self.scenario
        cs = ConstraintSet(list(self.spec.avoid[r]) + list(cons), list(self.spec.reach[r]))
        budget = self.call_time if call_time is None else min(call_time, self.call_time)
        if low is None:
            low = self.low if wait else self.no_wait()
        st = self.stats
        lp = plan_with_visits(low, sc.robots[r], sc, cs, seed=seed, deadline=self.deadline.sub(budget), warm=warm)
        calls, failures = f"{counter}_calls", f"{counter}_failures"
        st[calls] = st.get(calls, 0) + 1
        v = lp.stats.get("samples", 0)
        st["samples"] += v if isinstance(v, (int, float)) else 0
        # tree growth: 'expansions' where the planner counts them, else the nodes it added
        v = lp.stats.get("expansions", lp.stats.get("tree_nodes", 1) - 1)
        st["expansions"] += v if isinstance(v, (int, float)) else 0
        lp = meets_reach(lp, self.spec.reach[r])
        if not lp:
            st[failures] = st.get(failures, 0) + 1
        return lp

    def no_wait(self) -> LowLevelPlanner:
        """The team's low level without waiting replans (cBOT's ``warm_wait`` off), built once."""
        if self._low_no_wait is None:
            self._low_no_wait = with_params_off(self.low, {"warm_wait": 0.0})
        return self._low_no_wait

    def result(self, name: str, plans, status=Status.SOLVED, message: str = "", stats: dict | None = None) -> Result:
        sc = self.scenario
        trajs = [Trajectory.for_robot(r, plans[k].t, plans[k].states) for k, r in enumerate(sc.robots)] \
            if status == Status.SOLVED else []
        msg = "; ".join(m for m in (message, self.spec.message()) if m)
        return Result(sc.name, name, status, trajs, message=msg, stats={**self.stats, **(stats or {})})


def endpoint_blocking(scenario: Scenario, members=None, *, quick: bool = False, width: float = 1.0,
                      narrow: float | None = 2.0):
    """How often each member's start and goal lie on the other members' shortest paths in narrow places.

    A point ``p`` counts as on robot ``a``'s path when it lies within about
    ``width`` of it: with ``l1 = d(start_a, p)``, ``l2 = d(p, goal_a)`` and
    ``L = d(start_a, goal_a)``, the detour ``l1 + l2 - L`` is at most
    ``width^2 / 2 (1 / l1 + 1 / l2)`` (the detour of a point at distance
    ``w`` beside a straight path is ``w^2 / 2 (1 / l1 + 1 / l2)`` to first
    order). ``d`` is the geodesic grid distance around the obstacles
    (:class:`~stlplan.costtogo.CostToGo` fields from every member's start
    and goal, 2 per robot, about 5 ms each on the 30 m maps), or with
    ``quick`` the straight-line distance.

    Only starts and goals in narrow places count: where the footprint's
    clearance to the static obstacles and the bounds is below ``narrow``
    metres (None: everywhere). A robot standing in the open costs the
    robots that pass it a small detour; one standing in a corridor closes
    part of it. Without such points no distance field is built.

    Returns
    -------
    (starts, goals) : int arrays over ``members`` (in their order):
        ``starts[k]``: members whose path passes member k's start;
        ``goals[k]``: members whose path passes member k's goal.
    """
    from ..costtogo import CostToGo

    members = list(range(len(scenario.robots))) if members is None else list(members)
    R = [scenario.robots[k] for k in members]
    S = np.array([r.start_xy for r in R], float).reshape(-1, 2)
    G = np.array([r.goal_xy for r in R], float).reshape(-1, 2)
    P = np.concatenate([S, G])
    n = len(R)
    counts = np.ones(2 * n, bool)  # which points may count: counts[k] start k, counts[n + k] goal k
    if narrow is not None:
        world = World(scenario)
        for k, r in enumerate(R):
            ends = P[[k, n + k]]
            counts[[k, n + k]] = world.clearance(ends, r.shape, r.size) < narrow
    if not counts.any():
        return np.zeros(n, int), np.zeros(n, int)
    if quick or not scenario.obstacles:
        d_s = np.hypot(*(S[:, None, :] - P[None]).transpose(2, 0, 1))  # (n, 2n): from a's start to every point
        d_g = np.hypot(*(G[:, None, :] - P[None]).transpose(2, 0, 1))
    else:
        d_s = np.empty((n, 2 * n))
        d_g = np.empty((n, 2 * n))
        for a, r in enumerate(R):
            d_s[a] = CostToGo(scenario, r.start_xy, r.shape, r.size)(P)
            d_g[a] = CostToGo(scenario, r.goal_xy, r.shape, r.size)(P)
    lengths = d_g[np.arange(n), np.arange(n)]  # d(goal_a, start_a)
    tiny = 1e-9
    allowed = 0.5 * width * width * (1.0 / np.maximum(d_s, tiny) + 1.0 / np.maximum(d_g, tiny))
    on = d_s + d_g - lengths[:, None] <= allowed  # on[a, p]: point p on a's path
    on[np.arange(n), np.arange(n)] = False  # a robot's own start and goal
    on[np.arange(n), n + np.arange(n)] = False
    on &= counts[None, :]
    return on[:, :n].sum(0), on[:, n:].sum(0)


def priority_order(scenario: Scenario, members=None, *, quick: bool = False, rule: str = "blocking",
                   width: float = 1.0, narrow: float | None = 2.0) -> list[int]:
    """Members (default: all robots) in priority order, highest first.

    ``rule="length"``: longest lower-bound path first, ties by index. The
    bound is :func:`stlplan.geometry.shortest_path_length` (a visibility
    graph around the inflated obstacles; building it costs up to a second on
    a cluttered map), or with ``quick`` the straight-line distance.

    ``rule="blocking"`` (default): by ``goals - starts`` of
    :func:`endpoint_blocking` (``width``, ``narrow`` and ``quick`` passed on), then as
    ``"length"``. A robot whose start lies on many other robots' paths goes
    early (it leaves before they come), one whose goal lies on many paths
    goes late (it parks there after they have passed). In PP every robot
    planned before robot ``q`` treats ``q`` as absent, and every robot
    after it treats ``q``'s plan as an obstacle, parked at its goal for
    good: a goal in a corridor parked early walls it off, a start in a
    corridor crossed early traps its robot. On the 50-robot cross-hall
    (bench/RESULTS.md, section 6) this order took PPcBOT from 5 of 10 to
    10 of 10 in one sitting.
    """
    if rule not in ("blocking", "length"):
        raise ValueError(f"rule must be 'blocking' or 'length', got {rule!r}")
    members = list(range(len(scenario.robots))) if members is None else list(members)
    lb = {}
    for k in members:
        r = scenario.robots[k]
        if quick:
            lb[k] = float(np.hypot(*(r.goal_xy - r.start_xy)))
        else:
            lb[k] = shortest_path_length(scenario, r.start_xy, r.goal_xy, r.shape, r.size)
    if rule == "length" or len(members) < 2:
        return sorted(members, key=lambda k: (-lb[k], k))
    starts, goals = endpoint_blocking(scenario, members, quick=quick, width=width, narrow=narrow)
    score = {k: int(goals[a] - starts[a]) for a, k in enumerate(members)}
    return sorted(members, key=lambda k: (score[k], -lb[k], k))


def plan_in_order(team: Team, order, base_cons, *, seed: int, guarded=frozenset(), start_guard: float = 3.0,
                  fixed=None, reuse: dict | None = None):
    """Plan robots one after another, each avoiding those planned before it.

    Parameters
    ----------
    team : Team
    order : robot indices, highest priority first.
    base_cons : dict or list, robot index -> constraints it must meet anyway.
    seed : seed of this attempt (each call gets ``derive_seed(seed, robot)``).
    guarded : robots whose start footprints earlier robots avoid during
        ``[0, start_time + start_guard]``.
    fixed : dict robot -> plan of robots outside ``order`` that everyone avoids
        (t_e = inf); K-CBS passes none (its constraints are in ``base_cons``).
    reuse : dict robot -> plan from an earlier attempt, or None. A robot
        without base constraints keeps its earlier plan when that plan is
        still valid here (:func:`still_valid`: conflict-free against every
        robot before it and against the guards and rules), instead of being
        replanned; the dict is updated with every new plan, so after a failed
        attempt it holds the latest plan of every robot planned so far.

    Returns
    -------
    (plans, failed) : plans dict robot -> LowLevelPlan, or None and the robot that failed.
    """
    sc = team.scenario
    plans: dict[int, LowLevelPlan] = {}
    fixed = fixed or {}
    outside = [trajectory_constraint(sc, q, p) for q, p in fixed.items()]
    order = list(order)
    for pos, r in enumerate(order):
        cons = list(base_cons[r]) + outside
        cons += [trajectory_constraint(sc, q, plans[q]) for q in order[:pos]]
        before = {**fixed, **plans}
        cons += rule_constraints(team, r, before)
        guards = [start_guard_constraint(sc, q, start_guard) for q in order[pos + 1:] if q in guarded]
        cons += guards
        old = reuse.get(r) if reuse is not None and not base_cons[r] else None
        if old is not None and still_valid(team, r, old, before, guards):
            plans[r] = old
            team.stats["reused"] = team.stats.get("reused", 0) + 1
            continue
        lp = team.plan(r, cons, derive_seed(seed, r))
        if not lp:
            return None, r
        plans[r] = lp
        if reuse is not None:
            reuse[r] = lp
    return plans, None


def still_valid(team: Team, r: int, plan: LowLevelPlan, before: dict, guards) -> bool:
    """Whether robot ``r``'s ``plan`` meets what :func:`plan_in_order` would plan it against.

    Exactly (between samples too) conflict-free, in the K-CBS sense
    (footprints grown by epsilon, touching counts), with every plan of
    ``before``, and the spec's pairwise rules with them met; clear of the
    ``guards`` (start footprints) at its samples."""
    sc = team.scenario
    if before:
        # robots outside the check stand at their starts (detect_conflicts wants one trajectory per robot)
        mine = {**before, r: plan}
        full = [mine[k] if k in mine else (np.zeros(1), rob.start_xy[None]) for k, rob in enumerate(sc.robots)]
        if detect_conflicts(sc, full, mode="intersect", robots=[r, *before], involving=[r]):
            return False
        rules = [ru for ru in team.spec.pairs if r in (ru.i, ru.j) and (ru.j if ru.i == r else ru.i) in before]
        if rules and rule_conflicts(sc, full, rules):
            return False
    if guards:
        rob = sc.robots[r]
        cl = ConstraintSet(list(guards)).clearance_grid(np.asarray(plan.xy, float)[None], np.asarray(plan.t, float),
                                                        rob.shape, rob.size)
        if np.min(cl) <= 0.0:
            return False
    return True


def shorten(team: Team, plans: list, *, budget: float, excess: float, seed: int, valid, rounds: int = 1,
            low: LowLevelPlanner | None = None) -> list:
    """A length-improving pass over a solution (large teams; PP and K-CBS).

    Robots whose path is longer than ``(1 + excess)`` times their lower bound
    (:func:`~stlplan.geometry.shortest_path_length`) and at least 0.5 m
    longer are replanned, longest detour first, once per round, against every
    other robot's current plan as a moving obstacle (parked at its goal for
    good, as in PP, and the spec's pairwise rules); a new plan replaces the
    old one when it is shorter and ``valid(plans, r)`` (the planner's own
    conflict test of robot ``r`` against the others) holds, so the solution
    stays a solution after every step. ``rounds`` rounds at most (a plan
    kept frees room for the others, so a second round finds more; a round
    that keeps nothing ends the pass); the pass stops after ``budget``
    seconds (each call gets at most a fifth of it) or at the deadline.
    The calls use ``low`` (default: the team's low level, without waiting
    replans). Counted as ``shorten_calls`` / ``shorten_failures``, with
    ``shortened`` (plans replaced) and ``shorten_gain`` (metres saved).

    Why: in a crowd a robot planned around conflicts (the constraint tree's
    replans, an avoiding root, a late place in PP's order) keeps a detour
    that the final plans of the others no longer force; on the 50-robot
    cross-hall, one round over a K-CBS solution took the total from 1.23 to
    1.18 times the lower bound in 30 s, two rounds to 1.16 in 56 s
    (bench/RESULTS.md, section 7).

    Returns the plans (a new list; ``plans`` is not changed).
    """
    sc, st = team.scenario, team.stats
    plans = list(plans)
    st.setdefault("shortened", 0)
    st.setdefault("shorten_gain", 0.0)
    if budget <= 0:
        return plans
    end = team.deadline.elapsed() + budget
    if low is None:
        low = team.no_wait()
    length = np.array([p.path_length() for p in plans])
    lb = np.array([shortest_path_length(sc, r.start_xy, r.goal_xy, r.shape, r.size) for r in sc.robots])
    for rnd in range(rounds):
        over = length - lb
        todo = [int(k) for k in np.argsort(-over, kind="stable")
                if length[k] > (1.0 + excess) * lb[k] and over[k] >= 0.5]
        kept = 0
        for r in todo:
            left = min(end - team.deadline.elapsed(), team.deadline.remaining())
            if left <= 0.05:
                return plans
            others = {q: plans[q] for q in range(len(plans)) if q != r}
            cons = [trajectory_constraint(sc, q, p) for q, p in others.items()] + rule_constraints(team, r, others)
            lp = team.plan(r, cons, derive_seed(seed, 0x5407 + rnd, r), call_time=min(left, budget / 5.0),
                           counter="shorten", low=low)
            if not lp or lp.path_length() >= length[r] - 1e-6:
                continue
            trial = list(plans)
            trial[r] = lp
            if valid(trial, r):
                kept += 1
                st["shortened"] += 1
                st["shorten_gain"] += float(length[r] - lp.path_length())
                plans, length[r] = trial, lp.path_length()
        if not kept:
            break
    return plans


#: cBOT parameters switched off for teams larger than ``small_team`` (unless set explicitly).
LARGE_TEAM_LOW_LEVEL = {"connect_dist": 0.0, "warm_wait": 0.0}


def low_level_for(name: str, params: dict, n_robots: int, small_team: int) -> LowLevelPlanner:
    """The low-level planner of a multi-robot solve.

    For teams of more than ``small_team`` robots cBOT's goal connection and
    waiting replans are off (``LARGE_TEAM_LOW_LEVEL``) unless ``params`` sets
    them: on the indoor lab (3 robots) they cut STLcBOT from ~120 ms and
    12.5 m to ~40 ms and 11.0 m, while in 30-robot cross-halls they turned
    13-20 s solves into timeouts (bench/RESULTS.md).
    """
    low = make_planner(name, **params)
    if n_robots > small_team:
        low = with_params_off(low, {k: v for k, v in LARGE_TEAM_LOW_LEVEL.items() if k not in params})
    return low


def with_params_off(low: LowLevelPlanner, values: dict) -> LowLevelPlanner:
    """``low`` with those of ``values`` that its parameters have set (a new planner), else ``low``."""
    if low.params is None:
        return low
    known = {f.name for f in dataclasses.fields(low.params)}
    change = {k: v for k, v in values.items() if k in known}
    return type(low)(dataclasses.replace(low.params, **change)) if change else low


@dataclass(frozen=True)
class ShortenParams:
    """Parameters of the length-improving pass, shared by PP and K-CBS (their params extend this).

    Attributes
    ----------
    shorten_team, shorten_time, shorten_excess, shorten_rounds
        Teams of more than ``shorten_team`` robots get a length-improving
        pass (:func:`shorten`) of at most ``shorten_time`` seconds and
        ``shorten_rounds`` rounds after the first solution, over the robots
        longer than ``1 + shorten_excess`` times their lower bound (each
        replanned against all the others, kept when shorter and still
        conflict-free by the planner's own detection); ``shorten_time = 0``
        turns it off. Smaller teams are left as found: their paths are within
        2-10 % of the lower bound already (bench/RESULTS.md) and their
        runtimes are what counts. Defaults 20 s, 4 rounds, robots over 1.15x:
        with cBOT's compiled inner loop, on the 50-robot cross-hall, 10 seeds
        side by side, 25.1 s and 1.145 x the lower bound (median) against
        17.2 s and 1.183 with 15 s, 2 rounds over 1.2x; with the compiled
        hyperparameter steps too, 15.4 s and 1.121 in the grid
        (bench/RESULTS.md, sections 10 and 2).
    shorten_low_level : dict or None
        Low-level parameters of the pass's calls, over ``low_level_params``
        (checked like them). None: :data:`SHORTEN_LOW_LEVEL` where the low
        level has those parameters (cBOT's lead may arrive up to 5 s later
        than the earliest if that takes fewer moves; see :func:`shorten`).
    """

    shorten_team: int = 20
    shorten_time: float = 20.0
    shorten_excess: float = 0.15
    shorten_rounds: int = 4
    shorten_low_level: dict | None = None

    def __post_init__(self):
        if not self.shorten_time >= 0:
            raise ValueError(f"shorten_time must be >= 0, got {self.shorten_time!r}")
        if not self.shorten_excess >= 0:
            raise ValueError(f"shorten_excess must be >= 0, got {self.shorten_excess!r}")
        if not self.shorten_team >= 0:
            raise ValueError(f"shorten_team must be >= 0, got {self.shorten_team!r}")
        if not self.shorten_rounds >= 1:
            raise ValueError(f"shorten_rounds must be >= 1, got {self.shorten_rounds!r}")
        if self.shorten_low_level is not None and not isinstance(self.shorten_low_level, dict):
            raise ValueError(f"shorten_low_level must be a dict of low-level parameters or None, "
                             f"got {self.shorten_low_level!r}")


# --------------------------------------------------------------------------- PP
@dataclass(frozen=True)
class PPParams(ShortenParams):
    """Parameters of prioritized planning.

    Attributes
    ----------
    low_level : str
        Registered low-level planner (``cbot``, ``rrt``, ...).
    low_level_params : dict
        Its parameters, passed through.
    low_level_time : float
        Seconds per low-level call (capped by the time left).
    order : str
        The first order: ``"blocking"`` or ``"length"`` (:func:`priority_order`'s ``rule``).
    max_restarts : int
        Restarts after a failed attempt (guard the failed robot, or a new
        random order); then ``failed``.
    start_guard : float
        Seconds after ``start_time`` during which a guarded robot's start
        footprint is an obstacle for the robots planned before it.
    quick_order_below : float
        With a time limit under this many seconds the first order uses
        straight-line distances instead of the shortest-path lower bound
        (whose visibility graph alone may cost more than such a limit).
    small_team : int
        Teams of more than this many robots plan with cBOT's goal connection
        and waiting replans off (:func:`low_level_for`).
    reuse : bool
        A restart keeps each robot's latest plan while it is still valid
        against the robots now before it and the guards
        (:func:`plan_in_order`'s ``reuse``) instead of replanning every robot.
    promote : bool
        A guarded robot that fails again moves to the front of the order
        (once per robot; then random orders), which keeps most other plans
        valid for ``reuse``; off: a new random order at once.
    shorten_team, shorten_time, shorten_excess, shorten_rounds, shorten_low_level
        The length-improving pass (:class:`ShortenParams`).
    """

    low_level: str = "cbot"
    low_level_params: dict = field(default_factory=dict)
    low_level_time: float = 5.0
    order: str = "blocking"
    max_restarts: int = 100
    start_guard: float = 3.0
    quick_order_below: float = 2.0
    small_team: int = 4
    reuse: bool = True
    promote: bool = True

    def __post_init__(self):
        if self.order not in ("blocking", "length"):
            raise ValueError(f"order must be 'blocking' or 'length', got {self.order!r}")
        super().__post_init__()


#: Low-level parameters of the shortening pass's calls (where the low level has them).
SHORTEN_LOW_LEVEL = {"lead_slack": 5.0}


def shorten_planner(P, team: Team) -> LowLevelPlanner:
    """The low level of the shortening pass: the team's, without waiting replans, with
    ``P.shorten_low_level`` (None: :data:`SHORTEN_LOW_LEVEL` where it applies) over its parameters."""
    if P.shorten_low_level is None:
        return with_params_off(team.no_wait(), SHORTEN_LOW_LEVEL)
    low = low_level_for(P.low_level, {**P.low_level_params, **P.shorten_low_level}, len(team.scenario.robots),
                        P.small_team)
    return with_params_off(low, {"warm_wait": 0.0})


def shorten_setup(P, team: Team) -> LowLevelPlanner | None:
    """The pass's planner (:func:`shorten_planner`) when the team gets the pass, else None.

    Called when a solve starts, so that bad ``shorten_low_level`` values are
    reported before any planning."""
    if len(team.scenario.robots) <= P.shorten_team or P.shorten_time <= 0:
        return None
    return shorten_planner(P, team)


def shorten_if_large(P, team: Team, plans: list, seed: int, valid, low: LowLevelPlanner | None) -> list:
    """:func:`shorten` with the planner's ``shorten_*`` parameters and the planner ``low`` of
    :func:`shorten_setup` (None: no pass)."""
    if low is None:
        return plans
    return shorten(team, plans, budget=P.shorten_time, excess=P.shorten_excess, seed=seed, valid=valid,
                   rounds=P.shorten_rounds, low=low)


class PrioritizedPlanner(Planner):
    """Prioritized planning: robots in turn, each avoiding the ones before it."""

    Params = PPParams

    def _solve(self, scenario: Scenario, *, seed: int, deadline: Deadline) -> Result:
        P: PPParams = self.params
        low = low_level_for(P.low_level, P.low_level_params, len(scenario.robots), P.small_team)
        team = Team(scenario, low, deadline, P.low_level_time)
        pass_low = shorten_setup(P, team)
        N = len(scenario.robots)
        rng = np.random.default_rng(derive_seed(seed, 0x5050))
        order = priority_order(scenario, quick=deadline.remaining() < P.quick_order_below, rule=P.order)
        guarded: set[int] = set()
        base = [[] for _ in range(N)]
        restarts = 0
        found = 0  # conflicts the final check of a complete pass found (each one ends that pass)
        last = ""

        def stats(**more):
            # the stats every multi-robot result carries; PP has no constraint tree and merges nothing
            return {"restarts": restarts, "ct_nodes": 0, "merges": 0, "conflicts": found, **more}

        reuse = {} if P.reuse else None
        promoted: set[int] = set()
        while True:
            if deadline.expired():
                return team.result(self.name, None, Status.TIMEOUT, "time limit reached" + last, stats())
            plans, failed = plan_in_order(team, order, base, seed=derive_seed(seed, restarts), guarded=guarded,
                                          start_guard=P.start_guard, reuse=reuse)
            if plans is not None:
                full = [plans[k] for k in range(N)]
                left = detect_conflicts(scenario, full, mode="intersect") + rule_conflicts(scenario, full,
                                                                                          team.spec.pairs)
                if not left:
                    full = shorten_if_large(P, team, full, seed, lambda pl, r: still_valid(
                        team, r, pl[r], {q: p for q, p in enumerate(pl) if q != r}, []), pass_low)
                    return team.result(self.name, full, stats=stats(order=order))
                found += len(left)
                failed = left[0].j if left[0].j in plans else left[0].i
                last = f" (conflict left between {left[0].i} and {left[0].j})"
            else:
                last = f" (last failure: robot {scenario.robots[failed].name})"
            if deadline.expired():
                continue
            if restarts >= P.max_restarts:
                return team.result(self.name, None, Status.FAILED, f"no plan after {restarts} restarts" + last,
                                   stats())
            restarts += 1
            if failed not in guarded:
                guarded.add(failed)
            elif P.promote and failed not in promoted:
                promoted.add(failed)
                order = [failed] + [k for k in order if k != failed]
            else:
                order = [int(k) for k in rng.permutation(N)]


@dataclass(frozen=True)
class PPcBOTParams(PPParams):
    """PP over cBOT (see :class:`PPParams`)."""

    low_level: str = "cbot"


@dataclass(frozen=True)
class PPRRTParams(PPParams):
    """PP over the kinodynamic RRT (see :class:`PPParams`)."""

    low_level: str = "rrt"


@register("ppcbot", params=PPcBOTParams, summary="prioritized planning over cBOT (PPcBOT)")
class PPcBOT(PrioritizedPlanner):
    """Prioritized planning over cBOT (PPcBOT)."""


@register("pprrt", params=PPRRTParams, summary="prioritized planning over the kinodynamic RRT (PPRRT)")
class PPRRT(PrioritizedPlanner):
    """Prioritized planning over the kinodynamic RRT (PPRRT)."""
