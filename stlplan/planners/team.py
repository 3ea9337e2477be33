"""A team's shared state and the constraints one robot's plan puts on another.

:class:`Team` is one multi-robot solve's shared state: the scenario, the
low-level planner (configured for the team's size,
:func:`team_low_level`), the spec's constraints per robot, the deadline and
the counters. Every low-level call of PP, K-CBS, their meta-robots and the
shortening pass goes through :meth:`Team.plan` (spec constraints added,
visits planned as legs, reach-by deadlines checked, calls counted).
:func:`trajectory_constraint` turns a robot's plan into the moving footprint
the others avoid.
"""

from __future__ import annotations

import math

import numpy as np

from ..constraints import ConstraintSet, MovingFootprint
from ..errors import ParameterError
from ..model import Scenario
from ..result import Result, Status, Trajectory
from .base import LowLevelPlanner, Planner
from .explain import Failures, describe, is_budget_bound
from .plans import Deadline, LowLevelPlan
from .registry import make_planner, preset_class
from .spec import spec_constraints
from .visits import meets_reach, plan_with_visits

__all__ = ["Team", "TeamPlanner", "team_low_level", "trajectory_constraint", "rule_constraints", "start_guard_constraint",
           "check_team_params", "low_level_imports"]


def team_low_level(name: str, params: dict, n_robots: int, small_team: int) -> LowLevelPlanner:
    """The low-level planner ``name`` with ``params``, as a team of ``n_robots`` uses it
    (:meth:`~stlplan.planners.base.LowLevelPlanner.for_team`)."""
    low = make_planner(name, **params)
    if not isinstance(low, LowLevelPlanner):
        raise ParameterError(f"low_level: {name!r} is not a single-robot planner")
    return low.for_team(n_robots, small_team)


def check_team_params(P) -> None:
    """A team planner's low-level settings, checked when its parameters are made: ``low_level`` a
    registered single-robot planner, ``low_level_params`` (and ``shorten.low_level`` over them) its
    parameters, ``low_level_time`` positive."""
    if not isinstance(P.low_level, str):
        raise ParameterError(f"low_level: must be the name of a registered planner, got {P.low_level!r}")
    if not P.low_level_time > 0:
        raise ParameterError(f"low_level_time: must be > 0, got {P.low_level_time!r}")
    for what, params in (("low_level_params", P.low_level_params),
                         ("shorten.low_level", {**P.low_level_params, **(P.shorten.low_level or {})})):
        if not isinstance(params, dict):
            raise ParameterError(f"{what}: must be a dict of {P.low_level} parameters, got {params!r}")
        try:
            low = make_planner(P.low_level, **params)
        except ParameterError as e:
            raise ParameterError(f"{what}: {str(e).removeprefix(P.low_level + ': ')}") from None
        if not isinstance(low, LowLevelPlanner):
            raise ParameterError(f"low_level: {P.low_level!r} is not a single-robot planner")


#: kernels of the team's own pieces: the priority order's cost-to-go fields (grid Dijkstra, nearest-feature
#: fill) and the shortening pass's lower bounds (visibility-graph Dijkstra)
TEAM_KERNELS = ("grid_dijkstra", "nearest_feature", "graph_dijkstra")


def team_kernels(name: str) -> tuple[str, ...]:
    """The kernels of a team planner over the low level ``name``: the low level's and :data:`TEAM_KERNELS`."""
    return tuple(dict.fromkeys(preset_class(name).kernels + TEAM_KERNELS))


def low_level_imports(name: str, params: dict, scenario: Scenario | None) -> tuple[str, ...]:
    """The start-up imports of the team planner over ``name`` planning ``scenario``: its low level's and the
    conflict monitor's."""
    low = make_planner(name, **params)
    return low.startup_imports(scenario) + ("stlplan.stl.monitor",)


# --------------------------------------------------------------------------- constraints from plans
class TeamPlanner(Planner):
    """Base of the multi-robot planners over a registered low-level planner (``params.low_level``,
    ``params.low_level_params``): their kernels and start-up imports are the low level's."""

    @property
    def kernels(self) -> tuple[str, ...]:
        return team_kernels(self.params.low_level)

    def startup_imports(self, scenario=None) -> tuple[str, ...]:
        return low_level_imports(self.params.low_level, self.params.low_level_params, scenario)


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
    call_time_name : the parameter that sets ``call_time`` (named in failure messages)
    """

    def __init__(self, scenario: Scenario, low: LowLevelPlanner, deadline: Deadline, call_time: float,
                 call_time_name: str = "low_level_time"):
        if not isinstance(low, LowLevelPlanner):
            raise ParameterError(f"low_level: {low.name!r} is not a single-robot planner (a {type(low).__name__})")
        self.scenario, self.low, self.deadline, self.call_time = scenario, low, deadline, call_time
        self.call_time_name = call_time_name
        self.spec = spec_constraints(scenario)
        self.stats = {"low_level_calls": 0, "low_level_failures": 0, "samples": 0, "expansions": 0}
        #: the failed low-level calls per robot (counter "low_level" only), for the messages of a team that gives up
        self.failures = Failures()

    def plan(self, r: int, cons, seed: int, warm: LowLevelPlan | None = None,
             call_time: float | None = None, wait: bool = True, counter: str = "low_level",
             low: LowLevelPlanner | None = None, call_time_name: str | None = None) -> LowLevelPlan:
        """Plan robot ``r`` under ``cons`` (MovingFootprints) plus its spec constraints.

        ``warm``: its current plan, which the low-level planner may reuse;
        ``call_time``: seconds for this call (default: the team's);
        ``wait=False``: a low level that can answer with the warm plan delayed
        (cBOT's ``warm.wait``) must not; ``counter``: the call counts as
        ``<counter>_calls`` / ``<counter>_failures`` (``"soft"``: an attempt
        with extra avoidance constraints that may fail; ``"shorten"``: the
        shortening pass; neither counts as a low-level failure); ``low``: a
        planner to use for this call instead of the team's (``wait`` is then
        the caller's business); ``call_time_name``: the parameter that set ``call_time``. A failed plan's
        message says what the robot could not do and which parameter bound it
        (:mod:`stlplan.planners.explain`)."""
        sc = self.scenario
        cs = ConstraintSet(list(self.spec.avoid[r]) + list(cons), list(self.spec.reach[r]))
        if call_time is None or call_time >= self.call_time:
            budget, budget_name = self.call_time, self.call_time_name
        else:
            budget, budget_name = call_time, call_time_name or self.call_time_name
        if low is None:
            low = self.low if wait else self.low.without_waiting()
        st = self.stats
        sub = self.deadline.sub(budget)
        lp = plan_with_visits(low, sc.robots[r], sc, cs, seed=seed, deadline=sub, warm=warm)
        calls, failures = f"{counter}_calls", f"{counter}_failures"
        st[calls] = st.get(calls, 0) + 1
        v = lp.stats.get("samples", 0)
        st["samples"] += v if isinstance(v, (int, float)) else 0
        # tree growth: 'expansions' where the planner counts them, else the nodes it added
        v = lp.stats.get("expansions", lp.stats.get("tree_nodes", 1) - 1)
        st["expansions"] += v if isinstance(v, (int, float)) else 0
        if low.team_stats:
            tot = st.setdefault("low_level_totals", {})
            for k in low.team_stats:
                v = lp.stats.get(k)
                if isinstance(v, (int, float)) and not isinstance(v, bool):
                    tot[k] = tot.get(k, 0) + v
        lp = meets_reach(lp, self.spec.reach[r])
        if counter == "low_level":
            self.failures.call(r)
        if not lp:
            st[failures] = st.get(failures, 0) + 1
            bound = lp.status == Status.TIMEOUT and is_budget_bound(sub.end, self.deadline.end)
            lp.message = describe(sc, r, cs, len(self.spec.avoid[r]), lp, budget_name=budget_name, budget=budget,
                                  by_budget=bound, low_param="low_level_params")
            if counter == "low_level":
                self.failures.add(r, lp.message, bound)
        return lp

    def failure_note(self) -> str:
        """The robot whose low-level calls failed most, what it could not do and the parameter that bound it."""
        return self.failures.note(self.scenario)

    def result(self, name: str, plans, status=Status.SOLVED, message: str = "", stats: dict | None = None) -> Result:
        sc = self.scenario
        trajs = [Trajectory.for_robot(r, plans[k].t, plans[k].states) for k, r in enumerate(sc.robots)] \
            if status == Status.SOLVED else []
        note = self.failure_note() if status in (Status.TIMEOUT, Status.FAILED) else ""
        msg = "; ".join(m for m in (message, note, self.spec.message()) if m)
        return Result(sc.name, name, status, trajs, message=msg, stats={**self.stats, **(stats or {})})
