"""K-CBS and STL-KCBS: conflict-based search over a kinodynamic low-level planner (paper section V).

The high level is Kinodynamic Conflict-Based Search (Kottinger, Almagor,
Lahijanian, IROS 2022); STL-KCBS (the paper) changes how conflicts are found
and which one is resolved first. One class, :class:`KCBSPlanner`, built from
the *name* of a low-level planner (``make_planner(low_level,
**low_level_params)``), is registered four times:

=========  ==============  ==========================================
name       low level       conflict detection
=========  ==============  ==========================================
stlcbot    cbot            STL monitors (``mode="stl"``), STL-KCBS
stlrrt     rrt             STL monitors, STL-KCBS
kcbot      cbot            footprint intersection (``"intersect"``)
krrt       rrt             footprint intersection
=========  ==============  ==========================================

Constraint tree
    The root plans every robot alone (its spec constraints only). A node
    holds one plan per robot and, per robot, the constraints of its branch.
    The open list is ordered by **cost = sum of arrival times** (sum of
    costs, each plan's last sample time), ties by the **total path length**,
    then by creation order (so the search is deterministic). With
    ``focal_weight = 1`` the lowest-cost node is expanded (plain K-CBS).
    The default ``focal_weight = 1.2`` is a focal search (as in ECBS): among
    the open nodes whose cost is within 1.2 times the lowest, the one with
    the fewest conflicts is expanded (ties: the order above). Measured on
    ``make_env("cross-hall", 12)``, seeds 1 and 2: lowest-cost-first timed
    out at 40-60 s (200-700 nodes), focal 1.2 solved in 1.5-10 s (40-70
    nodes); on seed 1 its sums of costs (363 s STL-KCBS, 320 s K-CBS) were
    below PP's (383 s).
Conflicts
    :func:`stlplan.conflicts.detect_conflicts` on the node's plans (common
    grid, robots parked at their goals after arrival, between-samples check).
    STL-KCBS resolves the conflict with the most negative robustness first
    (ties: earliest) and never sees pairs whose robustness stays >= 0;
    K-CBS resolves the earliest (``conflict_order`` swaps the rules). On
    ``make_env("cross-hall", 20)``, seeds 1 and 2, 90 s: earliest-first
    (kcbot) solved both in 21-27 s, most-negative-first (stlcbot) one in
    61 s and timed out on the other; PP solved both in 4-8 s with 4-28 %
    higher sums of costs. With ``monitor_max_robots`` or fewer robots
    STL-KCBS runs the pairwise :class:`~stlplan.stl.Monitor` literally
    (Algorithm 2), otherwise the vectorized detector, which gives the same
    conflicts.
Splitting (i, j, [t_s, t_e])
    Two children. In the first, robot i gets the constraint "avoid j's
    footprint moving along j's current plan during [t_s - pad, t_e + pad]"
    (a :class:`~stlplan.constraints.MovingFootprint`, margin ``2 epsilon``,
    ``pad = pad_steps * dt`` so that a replan clears the conflict instead of
    shifting it by a step); when the padded interval reaches j's arrival the
    constraint runs to ``t_e = inf``: j is parked at its goal for good, so i
    must stay off that spot for good. Robot i (its whole meta-robot, if
    merged) is replanned under *all* constraints of its branch. The second
    child is the same with i and j swapped. A child whose replan fails is
    dropped. A single robot's replan starts from its current plan
    (``warm_replan``); in teams of at most ``small_team`` robots cBOT may
    answer with that plan delayed (waiting at the start, ``warm_wait``),
    kept as it is (with ``delay_check`` only when it leaves the robot
    without any conflict, else the robot is replanned without waiting);
    stats ``delays`` / ``delays_rejected``.
Merging (bound B = ``merge_bound``)
    Each node counts, per robot pair, the conflicts resolved between them
    along its branch. When a pair is about to be split for the (B+1)-th
    time, the two robots' groups are merged into one meta-robot instead:
    one child, in which the merged group is planned jointly by
    :func:`plan_group` (constraints between members are dropped, those from
    outside kept). Later conflicts with any member replan the whole group.
Restarts
    A tree is abandoned and the search restarts from a fresh root with new
    low-level seeds when its open list runs empty, when it has generated
    ``node_budget`` nodes, when it has run ``tree_time`` seconds, or when the
    root cannot be planned (with ``restart_on="failure"`` also at the first
    failed replan); at most ``max_restarts`` times, then ``failed``. The
    time limit ends everything with ``timeout``.

:func:`plan_group` plans a meta-robot. Over cBOT and with at most
``joint_max`` (4) members it is a composite-state search
(:func:`stlplan.planners.cbot_group.plan_joint`: cBOT over the members'
joint state and product window, with the clearance between members as a
third constraint model). Over another low level, or when the joint search
fails within the low-level budget, it is *prioritized coupled planning*:
the group's robots are planned in turn, each against those planned before
it as moving obstacles (and under its branch constraints), trying
``group_orders`` orders (longest lower bound first, its reverse, then
random orders); the first order whose plans are conflict-free among the
members wins. That fallback is incomplete, which the restarts partly make
up for.

Lazy children (``lazy_children``)
    When a conflict's first child already has no more conflicts than its
    parent, the second child is put into the open list unplanned (with the
    parent's cost and conflicts) and planned only if it is popped. On
    cross-hall and bugtrap teams of 20-50 robots (bench/RESULTS.md) this cut
    the runtime in 5 of 7 cases, and solved one that timed out without it.
Conflict avoidance (``avoid``; default: at crowded roots)
    The soft tie-breaking of a conflict avoidance table: the root's robots
    (``"root"``) or also every replan (``"all"``) first try to avoid the
    other robots' current plans within ``avoid_time``; ``"conflicts"``: a
    replan first tries to resolve all its robot's conflicts in the node at
    once. The extra constraints never enter a node. The root's robots go in
    :func:`~stlplan.planners.prioritized.priority_order` (robots that start
    in others' way first, robots that park in others' way last), so in a
    crowd the root is close to a prioritized-planning pass and the search
    resolves what that pass left. ``"auto"`` (default): the root is first
    planned plainly (every robot alone); when it has more than
    ``crowd_conflicts`` (4) conflicts per robot it is planned again with
    avoidance, each robot's plain plan as its fallback. Measured (bench/
    RESULTS.md, sections 2 and 6): avoidance costs length where plain K-CBS
    copes (3-9 % longer paths in small teams with 1 s attempts; +5-11 % in
    the 50-robot empty map, +3-7 % in the 50-robot bugtrap, with 5 s ones),
    while in the 50-robot cross-hall, whose plain roots have 5.3-5.5
    conflicts per robot (bugtrap 50: 2.6, cross-hall 30: 3.0, empty 50:
    0.7-1.5), plain K-CBS never finishes and the avoiding root is solved.
Shortening
    A solution of more than ``shorten_team`` robots gets a length-improving
    pass of at most ``shorten_time`` seconds
    (:func:`stlplan.planners.prioritized.shorten`): robots with long detours
    replanned against all the others, kept when shorter and still
    conflict-free by this planner's detection.

Result stats: ``ct_nodes`` (nodes generated), ``ct_expansions`` (nodes
expanded), ``conflicts`` (conflicts resolved by splitting or merging),
``merges`` (meta-robots formed; ``merge_failures`` the ones plan_group could
not plan), ``restarts``, ``low_level_calls``, ``low_level_failures``,
``samples`` and ``expansions`` (sums of the low-level planners' own
``samples`` and ``expansions``, or their ``tree_nodes - 1`` where they do not
count expansions), ``detect_s`` (seconds in conflict
detection), ``crowd_roots`` (roots planned again with avoidance, where any),
``shorten_calls``, ``shortened``, ``shorten_gain`` (m) where the pass ran.
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from ..conflicts import Conflict, common_grid, detect_conflicts, rule_conflicts, select_conflict
from ..constraints import ConstraintSet
from ..result import Result, Status
from ..model import Scenario
from .base import Deadline, LowLevelPlan, Planner, register
from .cbot import CBOTPlanner
from .cbot_group import plan_joint
from .prioritized import (ShortenParams, Team, derive_seed, low_level_for, plan_in_order, priority_order,
                          shorten_if_large, shorten_setup, trajectory_constraint)
from .spec import reach_ok

__all__ = ["KCBSParams", "KCBSPlanner", "plan_group", "conflict_constraint", "STLcBOT", "KcBOT", "STLRRT", "KRRT"]


@dataclass(frozen=True)
class KCBSParams(ShortenParams):
    """Parameters of K-CBS / STL-KCBS (defaults for ``stlcbot``).

    Attributes
    ----------
    low_level : str
        Registered low-level planner the high level is built from.
    low_level_params : dict
        Its parameters, passed through.
    detection : str
        ``"stl"`` (STL-KCBS: monitors, most negative robustness first) or
        ``"intersect"`` (K-CBS: footprint intersection, earliest first).
    merge_bound : int
        B: a pair is merged into a meta-robot instead of being split for the
        (B+1)-th time in a branch (the paper used 25 to 60).
    pad_steps : int
        Constraint intervals are widened by ``pad_steps * dt`` on each side.
    low_level_time : float
        Seconds per low-level call (capped by the time left).
    node_budget : int
        Nodes generated in one tree before a restart.
    tree_time : float or None
        Seconds one tree may run before a restart (None: the whole limit).
    max_restarts : int
        Restarts before giving up with ``failed``.
    restart_on : str
        ``"exhausted"``: a tree restarts when its open list is empty, its
        node budget or its time is used up, or its root fails; a child whose
        replan fails is only dropped. ``"failure"``: also on the first failed
        low-level replan (the eager "merge and restart" reading).
    group_orders : int
        Orders :func:`plan_group` tries for a meta-robot.
    start_guard : float
        In :func:`plan_group`, seconds a not-yet-planned member's start stays
        an obstacle for the members planned before it, when that member
        failed once (see :mod:`stlplan.planners.prioritized`).
    monitor_max_robots : int
        STL-KCBS uses the per-pair STL Monitor (Algorithm 2 as written) for
        teams of at most this many robots, the vectorized detector otherwise
        (same conflicts and robustness, tested; on the three-robot indoor lab
        the monitor cost about 15 ms of a 50-70 ms solve).
    between : bool
        Check conflicts between samples too (exactly).
    focal_weight : float
        w >= 1: expand, among open nodes with cost <= w * the lowest cost,
        the one with the fewest conflicts; 1 is plain lowest-cost-first.
    conflict_order : str or None
        Which conflict a node is split on: ``"robustness"`` (most negative
        first, ties earliest), ``"robustness-window"`` (most negative among
        those starting within ``order_window`` s of the earliest) or
        ``"earliest"``; None: the detection's own rule
        (``"robustness-window"`` for ``"stl"``, ``"earliest"`` for
        ``"intersect"``). Measured in bench/RESULTS.md: plain most-negative
        first builds about 1.5x more constraint-tree nodes on the crowded
        cross-hall than earliest-first; the window keeps the robustness order
        and most of that gain.
    order_window : float
        The window of ``"robustness-window"``, seconds.
    yield_span : float or None
        If set, a conflict's constraint lasts at least this many seconds from
        its (padded) start: the constrained robot yields to the other for
        longer than the conflict (fewer repeated conflicts of one pair).
    merge_on_deadlock : bool
        When neither child of a conflict can be planned (each robot is
        boxed in by the other, e.g. two starts side by side), merge the pair
        at once instead of dropping the node.
    warm_replan : bool
        Replans start from the robot's current plan (the low level keeps its
        part before the new constraint when it can; see ``CBOTPlanner.plan``).
    delay_check : bool
        Keep a delayed warm plan (cBOT's ``warm_wait``) only when it leaves
        the robot without conflicts, else replan without waiting (module
        docstring); off (default): every delay the low level finds is kept
        (on the indoor lab: 40 ms and 11.0 m off, 61 ms and 11.4 m on).
    small_team : int
        Teams of more than this many robots plan with cBOT's goal connection
        and waiting replans off
        (:func:`stlplan.planners.prioritized.low_level_for`).
    avoid : str
        Conflict avoidance (the soft tie-breaking of ICBS/ECBS's conflict
        avoidance table, for a sampling-based low level): ``"all"`` plans the
        root's robots in priority order, each first trying to avoid the ones
        planned before it, and every replan first tries to avoid every other
        robot's current plan; when that attempt fails within ``avoid_time``
        the robot is planned under its branch constraints only. The extra
        constraints are never part of a node (K-CBS's constraint tree is
        unchanged; only which of the valid plans the low level returns).
        ``"conflicts"``: a replan first tries to meet, besides its branch
        constraints, the constraints a split would add for every conflict the
        robot has in the node (all of them resolved at once when it
        succeeds). ``"root"``: only at the root; ``"none"``: plain K-CBS;
        ``"auto"``: ``"root"`` when the plain root is crowded (more than
        ``crowd_conflicts`` conflicts per robot), else ``"none"``.
    avoid_time : float or None
        Seconds of one avoiding attempt (None: ``low_level_time``; in the
        50-robot cross-hall 1 s attempts left two of four roots with too many
        conflicts to finish, 5 s ones none).
    crowd_conflicts : float
        ``avoid="auto"``: a root (every robot planned alone) with more than
        this many conflicts per robot is planned again with avoidance.
    joint_max : int
        Meta-robots of at most this many members are first planned in their
        composite state (:mod:`stlplan.planners.cbot_group`, cBOT low level
        only); 0 turns that off.
    shorten_team, shorten_time, shorten_excess, shorten_rounds, shorten_low_level
        The length-improving pass
        (:class:`stlplan.planners.prioritized.ShortenParams`; conflict-free
        by this planner's detection).
    lazy_children : bool
        Plan a conflict's second child only when needed: when the first
        child has no more conflicts than its parent, the second goes into the
        open list unplanned (with the parent's cost and conflicts, so it is
        popped only when it would have been expanded) and is planned then.
        Every child is still reachable; about half the low-level calls of a
        deep, narrow search are saved.
    """

    low_level: str = "cbot"
    low_level_params: dict = field(default_factory=dict)
    detection: str = "stl"
    merge_bound: int = 25
    pad_steps: int = 10
    low_level_time: float = 5.0
    node_budget: int = 2000
    tree_time: float | None = None
    max_restarts: int = 20
    restart_on: str = "exhausted"
    group_orders: int = 6
    start_guard: float = 3.0
    monitor_max_robots: int = 2
    between: bool = True
    focal_weight: float = 1.2
    conflict_order: str | None = None
    warm_replan: bool = True
    delay_check: bool = False
    small_team: int = 4
    order_window: float = 1.0
    merge_on_deadlock: bool = True
    yield_span: float | None = None
    avoid: str = "auto"
    avoid_time: float | None = None
    crowd_conflicts: float = 4.0
    lazy_children: bool = True
    joint_max: int = 4

    def __post_init__(self):
        super().__post_init__()
        if self.avoid not in ("auto", "all", "conflicts", "root", "none"):
            raise ValueError(f"avoid must be 'auto', 'all', 'conflicts', 'root' or 'none', got {self.avoid!r}")
        if self.avoid_time is not None and not self.avoid_time > 0:
            raise ValueError(f"avoid_time must be > 0 or None, got {self.avoid_time!r}")
        if not self.focal_weight >= 1.0:
            raise ValueError(f"focal_weight must be >= 1, got {self.focal_weight!r}")
        if self.detection not in ("stl", "intersect"):
            raise ValueError(f"detection must be 'stl' or 'intersect', got {self.detection!r}")
        if self.conflict_order not in (None, "robustness", "robustness-window", "earliest"):
            raise ValueError("conflict_order must be None, 'robustness', 'robustness-window' or 'earliest', "
                             f"got {self.conflict_order!r}")
        if self.restart_on not in ("exhausted", "failure"):
            raise ValueError(f"restart_on must be 'exhausted' or 'failure', got {self.restart_on!r}")
        if self.merge_bound < 0:
            raise ValueError("merge_bound must be >= 0")


@dataclass
class _Node:
    plans: list
    cons: list  # per robot: tuple of MovingFootprint
    group: list  # per robot: frozenset of the members of its meta-robot
    counts: dict  # (i, j) -> conflicts resolved between them in this branch
    conflicts: list
    cost: float = 0.0
    length: float = 0.0
    id: int = 0
    depth: int = 0

    def key(self):
        return (self.cost, self.length, self.id)


@dataclass
class _Pending:
    """A child not planned yet (``lazy_children``): robot ``a`` of ``parent`` to avoid ``b`` over ``c``.

    In the open list it stands with its parent's cost, length and conflicts."""

    parent: _Node
    c: Conflict
    a: int
    b: int
    count: int
    id: int

    @property
    def conflicts(self):
        return self.parent.conflicts

    def key(self):
        return (self.parent.cost, self.parent.length, self.id)


def conflict_constraint(scenario: Scenario, c: Conflict, owner: int, plan: LowLevelPlan, pad: float,
                        span: float | None = None):
    """The constraint "avoid ``owner``'s footprint along its plan during the padded conflict".

    ``span`` (seconds): the constraint lasts at least that long from its start
    (the constrained robot yields for longer than the conflict itself)."""
    t_s = max(0.0, c.t_s - pad)
    t_e = c.t_e + pad
    if span is not None:
        t_e = max(t_e, t_s + span)
    if c.rule is not None:  # a spec's pairwise rule: its margin, within its interval
        ru = c.rule
        t_e = ru.t_e if t_e >= plan.arrival - 1e-9 else min(t_e, ru.t_e)
        return trajectory_constraint(scenario, owner, plan, max(t_s, ru.t_s), t_e, ru.margin)
    if t_e >= plan.arrival - 1e-9:
        t_e = math.inf  # the owner is parked at its goal from then on
    return trajectory_constraint(scenario, owner, plan, t_s, t_e)


def _member_rule_conflicts(team: Team, members, plans: dict) -> list[Conflict]:
    """Violations of the spec's pairwise rules among a meta-robot's members."""
    rules = [ru for ru in team.spec.pairs if ru.i in members and ru.j in members]
    return rule_conflicts(team.scenario, plans, rules) if rules else []


def _plan_joint(team: Team, members, cons, *, seed: int, mode: str, between: bool):
    """The composite-state cBOT search for a meta-robot (``cbot_group.plan_joint``), or None."""
    sc = team.scenario
    sets = [ConstraintSet(list(team.spec.avoid[q]) + list(cons[q]), list(team.spec.reach[q])) for q in members]
    out = plan_joint(sc, members, sets, seed=seed, deadline=team.deadline.sub(team.call_time),
                     params=team.low.params)
    team.stats["joint_calls"] = team.stats.get("joint_calls", 0) + 1
    if out is not None:
        if any(team.spec.reach[q] and not reach_ok(out[q], team.spec.reach[q]) for q in members):
            out = None
        else:
            sub = sc.with_robots([sc.robots[q] for q in members])
            if detect_conflicts(sub, [out[q] for q in members], mode=mode, between=between) \
                    or _member_rule_conflicts(team, members, out):
                out = None
    if out is None:
        team.stats["joint_failures"] = team.stats.get("joint_failures", 0) + 1
    return out


def plan_group(team: Team, members, cons, *, seed: int, orders: int = 6, start_guard: float = 3.0,
               mode: str = "intersect", between: bool = True, joint_max: int = 0):
    """Plan a meta-robot: its members together under their branch constraints.

    With a cBOT low level and at most ``joint_max`` members, first the
    composite-state search (:func:`stlplan.planners.cbot_group.plan_joint`,
    within the low-level time budget). Otherwise, or when that fails,
    prioritized coupled planning (module docstring): ``orders`` orders are
    tried (longest lower bound first, its reverse, then random ones; a member
    that failed is guarded at its start in the next tries); the first whose
    plans have no conflict among the members is returned.

    Parameters
    ----------
    team : Team
    members : robot indices of the group.
    cons : per robot index, its branch constraints.
    seed : seed of this call.

    Returns
    -------
    dict robot -> LowLevelPlan, or None.
    """
    members = list(members)
    sc = team.scenario
    if joint_max and len(members) <= joint_max and isinstance(team.low, CBOTPlanner):
        plans = _plan_joint(team, members, cons, seed=seed, mode=mode, between=between)
        if plans is not None:
            return plans
    first = priority_order(sc, members, quick=team.deadline.remaining() < 2.0, rule="length")
    tried = [first, first[::-1]]
    rng = np.random.default_rng(derive_seed(seed, 0x6A))
    guarded: set[int] = set()
    k = 0
    while k < max(1, orders):
        if team.deadline.expired():
            return None
        order = tried[k] if k < len(tried) else [members[q] for q in rng.permutation(len(members))]
        plans, failed = plan_in_order(team, order, cons, seed=derive_seed(seed, k), guarded=guarded,
                                      start_guard=start_guard)
        k += 1
        if plans is None:
            guarded.add(failed)
            continue
        sub = sc.with_robots([sc.robots[q] for q in members])
        if not detect_conflicts(sub, [plans[q] for q in members], mode=mode, between=between) \
                and not _member_rule_conflicts(team, members, plans):
            return plans
    return None


class KCBSPlanner(Planner):
    """K-CBS / STL-KCBS over a low-level planner given by name (module docstring)."""

    Params = KCBSParams

    def _solve(self, scenario: Scenario, *, seed: int, deadline: Deadline) -> Result:
        P: KCBSParams = self.params
        low = low_level_for(P.low_level, P.low_level_params, len(scenario.robots), P.small_team)
        search = _Search(P, Team(scenario, low, deadline, P.low_level_time))
        return search.run(self.name, seed)


class _Search:
    """The state of one solve: parameters, team, counters."""

    def __init__(self, P: KCBSParams, team: Team):
        self.P, self.team = P, team
        self.stats = {"ct_nodes": 0, "ct_expansions": 0, "conflicts": 0, "merges": 0, "merge_failures": 0,
                      "restarts": 0, "deferred": 0, "deferred_planned": 0, "detect_s": 0.0}
        self.ids = itertools.count()
        order = P.conflict_order or ("robustness-window" if P.detection == "stl" else "earliest")
        self.order = {"robustness": "stl", "robustness-window": "stl-window", "earliest": "intersect"}[order]
        self.avoid_time = P.low_level_time if P.avoid_time is None else P.avoid_time
        self.pass_low = shorten_setup(P, team)

    # ------------------------------------------------------------------ helpers
    def _detect(self, plans, involving=None) -> list[Conflict]:
        P, sc = self.P, self.team.scenario
        method = "monitor" if P.detection == "stl" and len(sc.robots) <= P.monitor_max_robots else "hash"
        t0 = self.team.deadline.elapsed()
        grid = common_grid(plans, sc.dt)
        out = detect_conflicts(sc, mode=P.detection, between=P.between, method=method, involving=involving,
                               grid=grid)
        if self.team.spec.pairs:
            out = out + rule_conflicts(sc, plans, self.team.spec.pairs, involving=involving)
        self.stats["detect_s"] += self.team.deadline.elapsed() - t0
        return out

    def _finish_node(self, node: _Node, parent: _Node | None, changed, conflicts=None) -> _Node:
        """Cost, length, conflicts (``conflicts``: a root's, when known) and id of a new node."""
        node.cost = float(sum(p.arrival for p in node.plans))
        node.length = float(sum(p.path_length() for p in node.plans))
        if parent is None:
            node.conflicts = self._detect(node.plans) if conflicts is None else conflicts
        else:
            keep = [c for c in parent.conflicts if c.i not in changed and c.j not in changed]
            node.conflicts = sorted(keep + self._detect(node.plans, involving=changed),
                                    key=lambda c: (c.i, c.j, c.t_s))
        node.id = next(self.ids)
        self.stats["ct_nodes"] += 1
        return node

    def _replan(self, members, cons, seed: int, current=None, conflicts=None):
        """Plans of ``members`` under ``cons``: one robot alone, or a meta-robot.

        ``current``: the node's plans; a single robot's replan is warm-started
        from its current plan (the low level may keep the part before the new
        constraint) when ``warm_replan`` is on."""
        P = self.P
        members = sorted(members)
        if len(members) == 1:
            r = members[0]
            warm = current[r] if (current is not None and P.warm_replan) else None
            if P.avoid in ("all", "conflicts") and current is not None:
                sc = self.team.scenario
                if P.avoid == "all":
                    others = [q for q in range(len(current)) if q != r]
                    soft = [trajectory_constraint(sc, q, current[q]) for q in others]
                else:  # every conflict of r in this node, as the constraint a split would add
                    pad = P.pad_steps * sc.dt
                    soft = [conflict_constraint(sc, c, c.j if c.i == r else c.i, current[c.j if c.i == r else c.i],
                                                pad, P.yield_span) for c in (conflicts or ()) if r in (c.i, c.j)]
                lp = self.team.plan(r, tuple(cons[r]) + tuple(soft), seed, warm=warm, call_time=self.avoid_time,
                                    counter="soft")
                if lp:
                    return {r: lp}
            lp = self.team.plan(r, cons[r], seed, warm=warm)
            if lp and lp.stats.get("delay_s"):  # the low level kept the warm plan, started later
                self.stats["delays"] = self.stats.get("delays", 0) + 1
                if P.delay_check and current is not None:
                    lp = self._delay_or_replan(r, lp, cons[r], seed, warm, current)
            return {r: lp} if lp else None
        return plan_group(self.team, members, cons, seed=seed, orders=P.group_orders, start_guard=P.start_guard,
                          mode=P.detection, between=P.between, joint_max=P.joint_max)

    def _delay_or_replan(self, r: int, lp, cons, seed: int, warm, current):
        """A delayed warm plan (the low level waited at the start) is kept when it leaves robot r
        without any conflict; otherwise r is replanned without waiting (the delay stays the
        fallback when that replan fails). A delay shifts the whole plan in time: in a crowd it
        moves r into other robots, and keeping such delays made 30-robot halls time out."""
        plans = list(current)
        plans[r] = lp
        if not self._detect(plans, involving={r}):
            return lp
        alt = self.team.plan(r, cons, seed, warm=warm, wait=False)
        if not alt:
            return lp
        self.stats["delays_rejected"] = self.stats.get("delays_rejected", 0) + 1
        return alt

    # ------------------------------------------------------------------ search
    def run(self, name: str, seed: int) -> Result:
        P, team = self.P, self.team
        why = ""
        for restart in range(P.max_restarts + 1):
            if restart:
                self.stats["restarts"] += 1
            status, out = self._tree(seed, restart)
            if status == Status.SOLVED:
                plans = shorten_if_large(P, team, out.plans, seed, lambda pl, r: not self._detect(pl, involving=[r]),
                                         self.pass_low)
                return team.result(name, plans, stats=self.stats)
            if status == Status.TIMEOUT or team.deadline.expired():
                return team.result(name, None, Status.TIMEOUT, "time limit reached" + why, self.stats)
            why = f" (last tree: {out})"
        return team.result(name, None, Status.FAILED, f"no plan after {P.max_restarts} restarts{why}", self.stats)

    def _tree(self, seed: int, restart: int):
        """One constraint tree; returns (SOLVED, node), (TIMEOUT, where) or (FAILED, reason to restart)."""
        P, team = self.P, self.team
        sc = team.scenario
        N = len(sc.robots)
        deadline = team.deadline
        tree_deadline = deadline.sub(P.tree_time) if P.tree_time else deadline
        pad = P.pad_steps * sc.dt
        plans, why, known = self._root(seed, restart)
        if plans is None:
            return why
        root = _Node(plans, [() for _ in range(N)], [frozenset([r]) for r in range(N)], {}, [])
        root = self._finish_node(root, None, (), known)
        open_: list = [(root.key(), root)]
        generated = 1
        while open_:
            if deadline.expired():
                return Status.TIMEOUT, "search"
            if generated >= P.node_budget:
                return Status.FAILED, f"node budget {P.node_budget} reached"
            if tree_deadline.expired():
                return Status.FAILED, f"tree time {P.tree_time} s reached"
            node = self._pop(open_)
            if isinstance(node, _Pending):
                # a deferred second child: plan it now and put it in the open list
                pn = node
                child = self._child(pn.parent, pn.c, pn.a, pn.b, pn.count,
                                    derive_seed(seed, restart, pn.parent.id, pn.a), pad)
                self.stats["deferred_planned"] += 1
                if child is not None:
                    heapq.heappush(open_, (child.key(), child))
                    generated += 1
                continue
            self.stats["ct_expansions"] += 1
            c = select_conflict(node.conflicts, self.order, P.order_window)
            if c is None:
                return Status.SOLVED, node
            self.stats["conflicts"] += 1
            pair = (c.i, c.j)
            count = node.counts.get(pair, 0) + 1
            gi, gj = node.group[c.i], node.group[c.j]
            if count > P.merge_bound and gi != gj:
                child = self._merge(node, gi | gj, derive_seed(seed, restart, node.id, 0xE5))
                if child is not None:
                    heapq.heappush(open_, (child.key(), child))
                    generated += 1
                elif P.restart_on == "failure" and not deadline.expired():
                    return Status.FAILED, "meta-robot could not be planned"
                continue
            made = 0
            sides = ((c.i, c.j), (c.j, c.i))
            for k, (a, b) in enumerate(sides):
                if deadline.expired():
                    return Status.TIMEOUT, "search"
                child = self._child(node, c, a, b, count, derive_seed(seed, restart, node.id, a), pad)
                if child is None:
                    if P.restart_on == "failure" and not deadline.expired():
                        return Status.FAILED, f"replan of {sc.robots[a].name} failed"
                    continue
                heapq.heappush(open_, (child.key(), child))
                generated += 1
                made += 1
                if k == 0 and P.lazy_children and len(child.conflicts) <= len(node.conflicts):
                    # the first child already removed conflicts: the second waits in the open list
                    # (with the parent's cost and conflicts) and is planned only if it is popped
                    a2, b2 = sides[1]
                    pend = _Pending(node, c, a2, b2, count, next(self.ids))
                    heapq.heappush(open_, (pend.key(), pend))
                    self.stats["deferred"] += 1
                    break
            if made == 0 and gi != gj and P.merge_on_deadlock:
                # neither robot can be replanned around the other: plan the pair jointly
                child = self._merge(node, gi | gj, derive_seed(seed, restart, node.id, 0xD1))
                if child is not None:
                    heapq.heappush(open_, (child.key(), child))
                    generated += 1
        return Status.FAILED, "open list empty"

    def _root(self, seed: int, restart: int):
        """(plans, None, conflicts or None), or (None, (status, reason), None) when a robot cannot
        be planned.

        ``avoid="auto"``: every robot alone; when that root has more than
        ``crowd_conflicts`` conflicts per robot, the root is planned again
        with avoidance (each robot's plan alone is its fallback)."""
        P, team = self.P, self.team
        N = len(team.scenario.robots)
        if P.avoid != "auto":
            return (*self._plan_root(seed, restart, soft=P.avoid in ("root", "all")), None)
        alone, why = self._plan_root(seed, restart, soft=False)
        if alone is None:
            return None, why, None
        conflicts = self._detect(alone)
        if len(conflicts) <= P.crowd_conflicts * N:
            return alone, None, conflicts
        self.stats["crowd_roots"] = self.stats.get("crowd_roots", 0) + 1
        return (*self._plan_root(seed, restart, soft=True, alone=alone), None)

    def _plan_root(self, seed: int, restart: int, *, soft: bool, alone=None):
        """Every robot alone (``soft=False``, index order) or, with ``soft``, in
        :func:`~stlplan.planners.prioritized.priority_order`, each first trying to avoid the
        robots planned before it within ``avoid_time`` (else its plan of ``alone``, if given,
        or a plan alone)."""
        team = self.team
        sc = team.scenario
        deadline = team.deadline
        N = len(sc.robots)
        plans = [None] * N
        # straight-line distances: the measured setting (10/10 crowded cross-halls); with the grid's
        # geodesic distances, whose 16-neighbour metric blurs the order's 1 m tube, one of three
        # (bench/RESULTS.md, section 6)
        order = priority_order(sc, quick=True) if soft else range(N)
        done = []
        for r in order:
            s_r = derive_seed(seed, restart, 0, r)
            lp = None
            if soft and done:
                cons = [trajectory_constraint(sc, q, plans[q]) for q in done]
                lp = team.plan(r, cons, s_r, call_time=self.avoid_time, counter="soft")
            if not lp and alone is not None:
                lp = alone[r]
            if not lp:
                lp = team.plan(r, (), s_r)
            if not lp:
                if deadline.expired():
                    return None, (Status.TIMEOUT, "root")
                return None, (Status.FAILED, f"root: {sc.robots[r].name} could not be planned "
                                             f"({lp.message or lp.status})")
            plans[r] = lp
            done.append(r)
        return plans, None

    def _child(self, node: _Node, c: Conflict, a: int, b: int, count: int, seed: int, pad: float):
        """The child of ``node`` in which robot ``a`` (its meta-robot) avoids ``b`` over conflict ``c``."""
        P, sc = self.P, self.team.scenario
        con = conflict_constraint(sc, c, b, node.plans[b], pad, P.yield_span)
        cons = list(node.cons)
        cons[a] = node.cons[a] + (con,)
        members = node.group[a]
        new = self._replan(members, cons, seed, node.plans, node.conflicts)
        if new is None:
            return None
        plans = list(node.plans)
        for q, lp in new.items():
            plans[q] = lp
        counts = dict(node.counts)
        counts[(c.i, c.j)] = count
        child = _Node(plans, cons, list(node.group), counts, [], depth=node.depth + 1)
        return self._finish_node(child, node, set(members))

    def _pop(self, open_: list) -> _Node:
        w = self.P.focal_weight
        if w <= 1.0:
            return heapq.heappop(open_)[1]
        best = open_[0][0][0]
        focal = [k for k, (key, _) in enumerate(open_) if key[0] <= w * best + 1e-9]
        k = min(focal, key=lambda k: (len(open_[k][1].conflicts), open_[k][0]))
        node = open_[k][1]
        open_[k] = open_[-1]
        open_.pop()
        heapq.heapify(open_)
        return node

    def _merge(self, node: _Node, members: frozenset, seed: int) -> _Node | None:
        sc = self.team.scenario
        names = {sc.robots[q].name for q in members}
        cons = list(node.cons)
        for q in members:
            cons[q] = tuple(x for x in node.cons[q] if x.owner not in names)
        new = self._replan(members, cons, seed)
        if new is None:
            self.stats["merge_failures"] += 1
            return None
        self.stats["merges"] += 1
        plans = list(node.plans)
        for q, lp in new.items():
            plans[q] = lp
        group = [members if q in members else g for q, g in enumerate(node.group)]
        counts = {k: v for k, v in node.counts.items() if not (k[0] in members and k[1] in members)}
        child = _Node(plans, cons, group, counts, [], depth=node.depth + 1)
        return self._finish_node(child, node, set(members))


# --------------------------------------------------------------------------- the four registered planners
@dataclass(frozen=True)
class STLcBOTParams(KCBSParams):
    """STL-KCBS over cBOT, the paper's STLcBOT (see :class:`KCBSParams`)."""

    low_level: str = "cbot"
    detection: str = "stl"


@dataclass(frozen=True)
class KcBOTParams(KCBSParams):
    """K-CBS over cBOT (see :class:`KCBSParams`)."""

    low_level: str = "cbot"
    detection: str = "intersect"


@dataclass(frozen=True)
class STLRRTParams(KCBSParams):
    """STL-KCBS over the kinodynamic RRT (see :class:`KCBSParams`)."""

    low_level: str = "rrt"
    detection: str = "stl"


@dataclass(frozen=True)
class KRRTParams(KCBSParams):
    """K-CBS over the kinodynamic RRT (see :class:`KCBSParams`)."""

    low_level: str = "rrt"
    detection: str = "intersect"


@register("stlcbot", params=STLcBOTParams, summary="STL-KCBS over cBOT (the paper's STLcBOT)")
class STLcBOT(KCBSPlanner):
    """STL-KCBS over cBOT (the paper's STLcBOT)."""


@register("kcbot", params=KcBOTParams, summary="K-CBS over cBOT (KcBOT)")
class KcBOT(KCBSPlanner):
    """K-CBS over cBOT (KcBOT)."""


@register("stlrrt", params=STLRRTParams, summary="STL-KCBS over the kinodynamic RRT (STLRRT)")
class STLRRT(KCBSPlanner):
    """STL-KCBS over the kinodynamic RRT (STLRRT)."""


@register("krrt", params=KRRTParams, summary="K-CBS over the kinodynamic RRT (KRRT)")
class KRRT(KCBSPlanner):
    """K-CBS over the kinodynamic RRT (KRRT)."""
