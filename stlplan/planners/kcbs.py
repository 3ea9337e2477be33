"""K-CBS and STL-KCBS: conflict-based search over a kinodynamic low-level planner (paper section V).

The high level is Kinodynamic Conflict-Based Search (Kottinger, Almagor,
Lahijanian, IROS 2022); STL-KCBS (the paper) changes how conflicts are found
and which one is resolved first. One class, :class:`KCBSPlanner`, built from
the *name* of a low-level planner (``make_planner(low_level,
**low_level_params)``), is registered four times (:mod:`stlplan.planners.registry`):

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
    the fewest conflicts is expanded (ties: the order above;
    docs/decisions/004-kcbs-search-order-and-warm-replans.md).
Conflicts
    :func:`stlplan.conflicts.detect_conflicts` on the node's plans (common
    grid, robots parked at their goals after arrival, between-samples check).
    STL-KCBS resolves the conflict with the most negative robustness first
    (ties: earliest) and never sees pairs whose robustness stays >= 0;
    K-CBS resolves the earliest (``conflict_order`` swaps the rules; 004).
    With ``monitor_max_robots`` or fewer robots
    STL-KCBS runs the pairwise :class:`~stlplan.stl.Monitor` literally
    (Algorithm 2), otherwise the vectorized detector, which gives the same
    conflicts (docs/decisions/017-conflict-detection-method.md).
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
    answer with that plan delayed (waiting at the start, ``warm.wait``),
    kept as it is (with ``delay_check`` only when it leaves the robot
    without any conflict, else the robot is replanned without waiting);
    stats ``delays`` / ``delays_rejected``.
Merging (bound B = ``merge_bound``)
    Each node counts, per robot pair, the conflicts resolved between them
    along its branch. When a pair is about to be split for the (B+1)-th
    time, the two robots' groups are merged into one meta-robot instead:
    one child, in which the merged group is planned jointly by
    :func:`stlplan.planners.groups.plan_group` (constraints between members are dropped, those from
    outside kept). Later conflicts with any member replan the whole group.
Restarts
    A tree is abandoned and the search restarts from a fresh root with new
    low-level seeds when its open list runs empty, when it has generated
    ``node_budget`` nodes, when it has run ``tree_time`` seconds, or when the
    root cannot be planned (with ``restart_on="failure"`` also at the first
    failed replan); at most ``max_restarts`` times, then ``failed``. The
    time limit ends everything with ``timeout``.

:func:`~stlplan.planners.groups.plan_group` plans a meta-robot. Over a low
level that plans jointly (cBOT) and with at most ``joint_max`` (4) members
it is a composite-state search (:func:`stlplan.planners.cbot_group.plan_joint`:
cBOT over the members' joint state and product window, with the clearance
between members as a third constraint model). Over another low level, or when the joint search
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
    parent's cost and conflicts) and planned only if it is popped
    (docs/decisions/005-lazy-second-children.md).
Conflict avoidance (``avoid``; default: at crowded roots)
    The soft tie-breaking of a conflict avoidance table: the root's robots
    (``"root"``) or also every replan (``"all"``) first try to avoid the
    other robots' current plans within ``avoid_time``; ``"conflicts"``: a
    replan first tries to resolve all its robot's conflicts in the node at
    once. The extra constraints never enter a node. The root's robots go in
    :func:`~stlplan.planners.ordering.priority_order` (robots that start
    in others' way first, robots that park in others' way last), so in a
    crowd the root is close to a prioritized-planning pass and the search
    resolves what that pass left. ``"auto"`` (default): the root is first
    planned plainly (every robot alone); when it has more than
    ``crowd_conflicts`` (4) conflicts per robot it is planned again with
    avoidance, each robot's plain plan as its fallback: avoidance costs
    length where plain K-CBS copes, and only crowded roots (the 50-robot
    cross-hall's) need it (docs/decisions/007-conflict-avoidance-at-crowded-roots.md).
Shortening
    A solution of more than ``shorten.team`` robots gets a length-improving
    pass of at most ``shorten.time`` seconds
    (:func:`stlplan.planners.shorten.shorten`): robots with long detours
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


The parameters are :class:`~stlplan.planners.kcbs_params.KCBSParams`.
"""

from __future__ import annotations

import heapq
import itertools
import math
from dataclasses import dataclass, field

from ..conflicts import Conflict, common_grid, detect_conflicts, rule_conflicts, select_conflict
from ..model import Scenario
from ..result import Result, Status
from .plans import Deadline, LowLevelPlan, derive_seed
from .groups import plan_group
from .ordering import priority_order
from .kcbs_params import KCBSParams
from .shorten import shorten_if_large, shortening_planner
from .team import Team, TeamPlanner, team_low_level, trajectory_constraint

__all__ = ["KCBSParams", "KCBSPlanner", "conflict_constraint"]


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
    lens: list = field(default_factory=list)  # per robot: its plan's path length (m), kept from the parent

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


class KCBSPlanner(TeamPlanner):
    """K-CBS / STL-KCBS over a low-level planner given by name (module docstring)."""

    Params = KCBSParams

    def _solve(self, scenario: Scenario, *, seed: int, deadline: Deadline) -> Result:
        P: KCBSParams = self.params
        low = team_low_level(P.low_level, P.low_level_params, len(scenario.robots), P.small_team)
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
        self.pass_low = shortening_planner(P.shorten, team, P.low_level, P.low_level_params, P.small_team)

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
        if parent is None or len(parent.lens) != len(node.plans):
            node.lens = [p.path_length() for p in node.plans]
        else:  # only the replanned robots' lengths are new (the same sum, term by term, as from scratch)
            node.lens = list(parent.lens)
            for q in changed:
                node.lens[q] = node.plans[q].path_length()
        node.length = float(sum(node.lens))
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
                                    counter="soft", call_time_name="avoid_time")
                if lp:
                    return {r: lp}
            lp = self.team.plan(r, cons[r], seed, warm=warm)
            if lp and lp.stats.get("delay_s"):  # the low level kept the warm plan, started later
                self.stats["delays"] = self.stats.get("delays", 0) + 1
                if P.delay_check and current is not None:
                    lp = self._delay_or_replan(r, lp, cons[r], seed, warm, current)
            return {r: lp} if lp else None
        group = plan_group(self.team, members, cons, seed=seed, orders=P.group_orders, start_guard=P.start_guard,
                           mode=P.detection, between=P.between, joint_max=P.joint_max)
        return group.plans if group else None

    def _delay_or_replan(self, r: int, lp, cons, seed: int, warm, current):
        """A delayed warm plan (the low level waited at the start) is kept when it leaves robot r
        without any conflict; otherwise r is replanned without waiting (the delay stays the
        fallback when that replan fails). A delay shifts the whole plan in time: in a crowd it
        moves r into other robots (docs/decisions/003-goal-connection-and-waiting-replans-in-small-teams.md)."""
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
                plans = shorten_if_large(P.shorten, team, out.plans, seed,
                                         lambda pl, r: not self._detect(pl, involving=[r]), self.pass_low)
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
            deadline.report(planned=N, conflicts=len(node.conflicts), ct_nodes=self.stats["ct_nodes"],
                            restarts=self.stats["restarts"])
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
        # straight-line distances (docs/decisions/007-conflict-avoidance-at-crowded-roots.md: the grid's
        # geodesic distances, whose 16-neighbour metric blurs the order's 1 m tube, did worse)
        order = priority_order(sc, quick=True) if soft else range(N)
        done = []
        deadline.report(planned=0)
        for r in order:
            s_r = derive_seed(seed, restart, 0, r)
            lp = None
            if soft and done:
                cons = [trajectory_constraint(sc, q, plans[q]) for q in done]
                lp = team.plan(r, cons, s_r, call_time=self.avoid_time, counter="soft", call_time_name="avoid_time")
            if not lp and alone is not None:
                lp = alone[r]
            if not lp:
                lp = team.plan(r, (), s_r)
            if not lp:
                if deadline.expired():
                    return None, (Status.TIMEOUT, "root")
                return None, (Status.FAILED, f"root: {sc.robots[r].name} could not be planned")
            plans[r] = lp
            done.append(r)
            deadline.report(planned=len(done))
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
