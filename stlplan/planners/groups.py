"""Meta-robots of K-CBS: a group of robots planned together.

K-CBS merges a pair of robots that keep conflicting into a meta-robot and
plans its members together under their branch constraints
(:func:`plan_group`): first in their composite state when the low level
can (:meth:`~stlplan.planners.base.LowLevelPlanner.plan_joint`), else by
prioritized coupled planning (the members in turn, each against those
before it, over a few orders).
"""

from __future__ import annotations

import numpy as np

from ..conflicts import Conflict, detect_conflicts, rule_conflicts
from ..constraints import ConstraintSet
from ..result import Status
from .plans import GroupPlan, derive_seed
from .ordering import priority_order
from .prioritized import plan_in_order
from .spec import reach_ok
from .team import Team

__all__ = ["plan_group"]


def _member_rule_conflicts(team: Team, members, plans: dict) -> list[Conflict]:
    """Violations of the spec's pairwise rules among a meta-robot's members."""
    rules = [ru for ru in team.spec.pairs if ru.i in members and ru.j in members]
    return rule_conflicts(team.scenario, plans, rules) if rules else []


def _plan_joint(team: Team, members, cons, *, seed: int, mode: str, between: bool) -> GroupPlan:
    """The low level's composite-state search for a meta-robot (its ``plan_joint``), checked: the
    reach-by deadlines, no conflict among the members, the spec's pairwise rules among them."""
    sc = team.scenario
    sets = [ConstraintSet(list(team.spec.avoid[q]) + list(cons[q]), list(team.spec.reach[q])) for q in members]
    out = team.low.plan_joint(sc, members, sets, seed=seed, deadline=team.deadline.sub(team.call_time))
    team.stats["joint_calls"] = team.stats.get("joint_calls", 0) + 1
    if out:
        if any(team.spec.reach[q] and not reach_ok(out.plans[q], team.spec.reach[q]) for q in members):
            out = GroupPlan(Status.FAILED, message="the joint plan misses a reach-by deadline", stats=out.stats)
        else:
            sub = sc.with_robots([sc.robots[q] for q in members])
            if detect_conflicts(sub, [out.plans[q] for q in members], mode=mode, between=between) \
                    or _member_rule_conflicts(team, members, out.plans):
                out = GroupPlan(Status.FAILED, message="the joint plan has conflicts among the members",
                                stats=out.stats)
    if not out:
        team.stats["joint_failures"] = team.stats.get("joint_failures", 0) + 1
    return out


def plan_group(team: Team, members, cons, *, seed: int, orders: int = 6, start_guard: float = 3.0,
               mode: str = "intersect", between: bool = True, joint_max: int = 0) -> GroupPlan:
    """Plan a meta-robot: its members together under their branch constraints.

    With a low level that plans groups jointly
    (:attr:`~stlplan.planners.base.LowLevelPlanner.plans_jointly`: cBOT,
    :func:`stlplan.planners.cbot_group.plan_joint`) and at most ``joint_max``
    members, first the composite-state search, within the low-level time
    budget. Otherwise, or when that fails,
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
    GroupPlan
        Solved with every member's plan, or failed / timeout with the reason.
    """
    members = list(members)
    sc = team.scenario
    if joint_max and len(members) <= joint_max and team.low.plans_jointly:
        joint = _plan_joint(team, members, cons, seed=seed, mode=mode, between=between)
        if joint:
            return joint
    first = priority_order(sc, members, quick=team.deadline.remaining() < 2.0, rule="length")
    tried = [first, first[::-1]]
    rng = np.random.default_rng(derive_seed(seed, 0x6A))
    guarded: set[int] = set()
    k = 0
    while k < max(1, orders):
        if team.deadline.expired():
            return GroupPlan(Status.TIMEOUT, message="time limit reached")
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
            return GroupPlan(Status.SOLVED, plans)
    return GroupPlan(Status.FAILED, message=f"no conflict-free plans of the group in {max(1, orders)} orders")
