"""Prioritized planning (PP) over a low-level planner, and the team machinery it shares with K-CBS.

PP (``ppcbot``, ``pprrt``; Erdmann & Lozano-Perez 1987, the baseline of Ma et
al. 2019): robots are planned one after another, each against every robot
planned before it as a moving obstacle (a
:class:`~stlplan.constraints.MovingFootprint` over that robot's whole plan,
``t_e = inf``: it keeps resting at its goal after arrival).

Order
    Longest lower-bound path first
    (:func:`stlplan.geometry.shortest_path_length` from start to goal around
    the inflated obstacles), ties by robot index; straight-line distance
    instead when the time limit is under ``quick_order_below`` seconds.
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
    same order is tried again; otherwise a new random order (seeded). At most
    ``max_restarts`` restarts, within the time limit.

The same sequential routine (:func:`plan_in_order`) plans the meta-robots of
K-CBS (:func:`stlplan.planners.kcbs.plan_group`).

MA-STL ``spec``
    Conjuncts of a top-level conjunction of the forms ``F[a,b](reach(r, c))``,
    ``F[a,b](dist_goal(r) < c)``, ``F[a,b](dist_point(r, x, y) < c)`` become
    :class:`~stlplan.constraints.ReachBy` constraints, planned by
    :func:`stlplan.planners.base.plan_with_visits` (a deadline at the goal is
    the plan's horizon; a waypoint elsewhere is a leg to it, within its
    window, before the leg to the goal) *and* checked on every returned plan
    (a plan that misses one is a failed plan);
    ``G[a,b](!in_box(r, x0, y0, x1, y1))``,
    ``G[a,b](in_box(...) < c)``, ``G[a,b](dist_point(r, x, y) > d)`` become
    static :class:`MovingFootprint` squares active over ``[a, b]`` (a
    rectangle is covered by squares whose union is exactly the rectangle;
    ``margin = -size`` turns the footprint clearance into the position's
    distance to the square), and so does ``G[a,b](in_box(r, ...) > c)`` for
    the space around the box (stay inside); ``F[a,b](in_box(r, ...) > c)``
    is a visit of the largest square inside the (shrunk) box;
    ``G[a,b](dist_inf(i, j) > d)``, ``G[a,b](dist2(i, j) > d)`` and
    ``G[a,b](clear(i, j) > d)`` become
    :class:`~stlplan.conflicts.PairRule` s on the footprint clearance (PP:
    constraints against the robots planned before; K-CBS: conflicts like
    the safety ones, :func:`stlplan.conflicts.rule_conflicts`, split into
    constraints with the rule's margin over its interval). Every other
    conjunct is reported in the result's message as "not enforced
    (monitored only)"; the mission robustness in ``metrics`` covers all of it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from ..conflicts import PairRule, detect_conflicts, rule_conflicts
from ..constraints import ConstraintSet, MovingFootprint, ReachBy
from ..geometry import shortest_path_length
from ..result import Result, Status, Trajectory
from ..scenario import Scenario
from ..stl.formula import And, Always, Eventually, Formula, Not, Predicate
from .base import Deadline, LowLevelPlan, LowLevelPlanner, Planner, make_planner, plan_with_visits, register

__all__ = ["PPParams", "PrioritizedPlanner", "Team", "SpecConstraints", "spec_constraints", "plan_in_order",
           "trajectory_constraint", "rule_constraints", "start_guard_constraint", "derive_seed", "priority_order",
           "low_level_for"]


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


# --------------------------------------------------------------------------- the spec
@dataclass
class SpecConstraints:
    """What the MA-STL ``spec`` asks of each robot, as low-level constraints.

    ``avoid[k]`` and ``reach[k]`` for robot index ``k``; ``enforced`` and
    ``monitored`` list the conjuncts' texts.
    """

    avoid: list[list[MovingFootprint]]
    reach: list[list[ReachBy]]
    pairs: list[PairRule] = field(default_factory=list)
    enforced: list[str] = field(default_factory=list)
    monitored: list[str] = field(default_factory=list)

    def message(self) -> str:
        parts = []
        if self.enforced:
            parts.append("spec enforced: " + "; ".join(self.enforced))
        if self.monitored:
            parts.append("spec not enforced (monitored only): " + "; ".join(self.monitored))
        return ". ".join(parts)


def _literal(f: Formula):
    """``(signal, c, k)`` meaning ``c * signal + k >= 0`` for a one-signal literal, else None."""
    neg = False
    while isinstance(f, Not):
        neg, f = not neg, f.child
    if not isinstance(f, Predicate) or len(f.coeffs) != 1:
        return None
    (sig, c), k = f.coeffs[0], f.const
    return (sig, -c, -k) if neg else (sig, c, k)


def _squares(x0: float, y0: float, x1: float, y1: float) -> list[tuple[float, float, float]]:
    """Squares (cx, cy, half) whose union is exactly the rectangle [x0, x1] x [y0, y1]."""
    w, h = x1 - x0, y1 - y0
    side = min(w, h)
    half = 0.5 * side
    n = max(1, int(math.ceil(max(w, h) / side - 1e-9)))
    if w >= h:
        cs = np.linspace(x0 + half, x1 - half, n) if n > 1 else np.array([0.5 * (x0 + x1)])
        return [(float(c), 0.5 * (y0 + y1), half) for c in cs]
    cs = np.linspace(y0 + half, y1 - half, n) if n > 1 else np.array([0.5 * (y0 + y1)])
    return [(0.5 * (x0 + x1), float(c), half) for c in cs]


def spec_constraints(scenario: Scenario) -> SpecConstraints:
    """Split ``scenario.spec`` into enforced constraints and monitored-only conjuncts (module docstring)."""
    N = len(scenario.robots)
    out = SpecConstraints([[] for _ in range(N)], [[] for _ in range(N)])
    if not scenario.spec:
        return out
    from ..stl.parser import parse

    f = parse(scenario.spec)
    stack, conj = [f], []
    while stack:
        g = stack.pop()
        if isinstance(g, And):
            stack.extend(reversed(g.children))
        else:
            conj.append(g)
    names = {r.name: k for k, r in enumerate(scenario.robots)}
    for g in conj:
        done = False
        lit = _literal(g.child) if isinstance(g, (Always, Eventually)) else None
        if lit is not None:
            sig, c, k = lit
            rname = sig.args[0] if sig.args and isinstance(sig.args[0], str) else None
            ri = names.get(rname)
            rj = names.get(sig.args[1]) if len(sig.args) == 2 and isinstance(sig.args[1], str) else None
            if isinstance(g, Always) and c > 0 and sig.name in ("dist_inf", "dist2", "clear") and ri is not None \
                    and rj is not None and ri != rj:
                done = _add_pair(out, scenario, ri, rj, sig.name, -k / c, g.a, g.b)
            elif ri is not None and c != 0:
                robot = scenario.robots[ri]
                bound = -k / c  # c > 0: sig >= bound; c < 0: sig <= bound
                a, b = g.a, g.b
                if isinstance(g, Eventually) and c < 0 and sig.name in ("dist_goal", "dist_point") \
                        and bound > 0:
                    center = tuple(robot.goal) if sig.name == "dist_goal" else (sig.args[1], sig.args[2])
                    out.reach[ri].append(ReachBy((float(center[0]), float(center[1])), float(bound), a, b))
                    done = True
                elif isinstance(g, Eventually) and c > 0 and sig.name == "reach" and sig.args[1] - bound > 0:
                    out.reach[ri].append(ReachBy(tuple(map(float, robot.goal)), float(sig.args[1] - bound), a, b))
                    done = True
                elif isinstance(g, Always) and c > 0 and sig.name == "dist_point" and bound > 0:
                    sq = [(sig.args[1], sig.args[2], bound)]
                    done = _add_avoid(out, scenario, ri, sq, a, b, len(out.enforced))
                elif isinstance(g, Always) and c < 0 and sig.name == "in_box":
                    x0, y0, x1, y1 = sig.args[1:5]
                    m = bound  # in_box <= m: the box shrunk by m (grown by -m) is forbidden
                    x0, y0, x1, y1 = x0 + m, y0 + m, x1 - m, y1 - m
                    if x1 > x0 and y1 > y0:
                        done = _add_avoid(out, scenario, ri, _squares(x0, y0, x1, y1), a, b, len(out.enforced))
                elif c > 0 and sig.name == "in_box":
                    # in_box >= m: the position is inside the box shrunk by m
                    m = bound
                    x0, y0, x1, y1 = sig.args[1] + m, sig.args[2] + m, sig.args[3] - m, sig.args[4] - m
                    if x1 > x0 and y1 > y0 and isinstance(g, Always):
                        # stay inside during [a, b]: everything around the box is avoided then
                        rects = _around(scenario.bounds, robot.size, x0, y0, x1, y1)
                        squares = [q for rc in rects for q in _squares(*rc)]
                        done = _add_avoid(out, scenario, ri, squares, a, b, len(out.enforced))
                    elif x1 > x0 and y1 > y0:
                        # visit: the largest square inside the box, around its centre
                        half = 0.5 * min(x1 - x0, y1 - y0)
                        out.reach[ri].append(ReachBy((0.5 * (x0 + x1), 0.5 * (y0 + y1)), float(half), a, b))
                        done = True
        (out.enforced if done else out.monitored).append(str(g))
    return out


def _around(bounds, size: float, x0: float, y0: float, x1: float, y1: float) -> list[tuple]:
    """Rectangles covering the workspace (with room for a footprint of ``size``) outside the box."""
    bx0, by0, bx1, by1 = (bounds[0] - size - 1.0, bounds[1] - size - 1.0, bounds[2] + size + 1.0,
                          bounds[3] + size + 1.0)
    x0, x1 = max(x0, bx0), min(x1, bx1)
    y0, y1 = max(y0, by0), min(y1, by1)
    rects = [(bx0, by0, x0, by1), (x1, by0, bx1, by1), (x0, by0, x1, y0), (x0, y1, x1, by1)]
    return [r for r in rects if r[2] - r[0] > 1e-9 and r[3] - r[1] > 1e-9]


def _add_pair(out: SpecConstraints, scenario: Scenario, ri: int, rj: int, name: str, bound: float,
              a: float, b: float) -> bool:
    """``G[a,b](name(ri, rj) >= bound)`` as a PairRule on the footprint clearance (pair_clearance).

    ``clear`` is that clearance; ``dist2``: every pair_clearance is at most
    the centre distance minus both sizes, so ``clearance > bound - s_i - s_j``
    implies it; ``dist_inf``: exactly that for two boxes (their clearance is
    inf-norm), else ``sqrt 2 bound - s_i - s_j`` (the Euclidean bound). A
    rule the safety margin ``2 epsilon`` already implies adds nothing."""
    r1, r2 = scenario.robots[ri], scenario.robots[rj]
    if name == "clear":
        m = bound
    elif name == "dist2" or (r1.shape == "box" and r2.shape == "box"):
        m = bound - r1.size - r2.size
    else:
        m = math.sqrt(2.0) * bound - r1.size - r2.size
    if m > 2.0 * scenario.epsilon:
        out.pairs.append(PairRule(min(ri, rj), max(ri, rj), float(a), float(b), float(m)))
    return True


def _add_avoid(out: SpecConstraints, scenario: Scenario, ri: int, squares, a: float, b: float, tag: int) -> bool:
    robot = scenario.robots[ri]
    for cx, cy, half in squares:
        # clearance of the footprint to the square plus the robot's own size: the position's
        # inf-norm distance to the square (box robot) or Euclidean distance (disc robot)
        out.avoid[ri].append(MovingFootprint(f"spec{tag}", np.zeros(1), np.array([[cx, cy]], float), "box",
                                             float(half), float(a), float(b), -float(robot.size)))
    return True


def reach_ok(plan: LowLevelPlan, reach: list[ReachBy]) -> bool:
    """Whether the plan (holding its last sample) meets every ReachBy."""
    for rb in reach:
        t = plan.t
        ts = np.r_[t[(t >= rb.t_s - 1e-9) & (t <= rb.t_e + 1e-9)], rb.t_s, min(rb.t_e, max(rb.t_s, t[-1]))]
        x = np.interp(ts, t, plan.xy[:, 0])
        y = np.interp(ts, t, plan.xy[:, 1])
        d = np.maximum(np.abs(x - rb.center[0]), np.abs(y - rb.center[1]))
        if not np.any(d <= rb.radius + 1e-12):
            return False
    return True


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
             call_time: float | None = None, soft: bool = False, wait: bool = True) -> LowLevelPlan:
        """Plan robot ``r`` under ``cons`` (MovingFootprints) plus its spec constraints.

        ``warm``: its current plan, which the low-level planner may reuse;
        ``call_time``: seconds for this call (default: the team's); ``soft``:
        an attempt with extra avoidance constraints that may fail (counted as
        ``soft_calls`` / ``soft_failures``, not as low-level failures);
        ``wait=False``: a low level that can answer with the warm plan delayed
        (cBOT's ``warm_wait``) must not."""
        sc = self.scenario
        cs = ConstraintSet(list(self.spec.avoid[r]) + list(cons), list(self.spec.reach[r]))
        budget = self.call_time if call_time is None else min(call_time, self.call_time)
        low = self.low if wait else self._no_wait()
        lp = plan_with_visits(low, sc.robots[r], sc, cs, seed=seed, deadline=self.deadline.sub(budget), warm=warm)
        st = self.stats
        calls, failures = ("soft_calls", "soft_failures") if soft else ("low_level_calls", "low_level_failures")
        st[calls] = st.get(calls, 0) + 1
        v = lp.stats.get("samples", 0)
        st["samples"] += v if isinstance(v, (int, float)) else 0
        # tree growth: 'expansions' where the planner counts them, else the nodes it added
        v = lp.stats.get("expansions", lp.stats.get("tree_nodes", 1) - 1)
        st["expansions"] += v if isinstance(v, (int, float)) else 0
        if lp and self.spec.reach[r] and not reach_ok(lp, self.spec.reach[r]):
            lp = LowLevelPlan(Status.FAILED, stats=lp.stats, message="plan misses a reach-by deadline of the spec")
        if not lp:
            st[failures] = st.get(failures, 0) + 1
        return lp

    def _no_wait(self) -> LowLevelPlanner:
        if self._low_no_wait is None:
            self._low_no_wait = with_params_off(self.low, {"warm_wait": 0.0})
        return self._low_no_wait

    def result(self, name: str, plans, status=Status.SOLVED, message: str = "", stats: dict | None = None) -> Result:
        sc = self.scenario
        trajs = [Trajectory.for_robot(r, plans[k].t, plans[k].states) for k, r in enumerate(sc.robots)] \
            if status == Status.SOLVED else []
        msg = "; ".join(m for m in (message, self.spec.message()) if m)
        return Result(sc.name, name, status, trajs, message=msg, stats={**self.stats, **(stats or {})})


def priority_order(scenario: Scenario, members=None, *, quick: bool = False) -> list[int]:
    """Members (default: all robots) by longest lower-bound path first, ties by index.

    The bound is :func:`stlplan.geometry.shortest_path_length` (a visibility
    graph around the inflated obstacles; building it costs up to a second on
    a cluttered map), or with ``quick`` the straight-line distance.
    """
    members = list(range(len(scenario.robots))) if members is None else list(members)
    lb = {}
    for k in members:
        r = scenario.robots[k]
        if quick:
            lb[k] = float(np.hypot(*(r.goal_xy - r.start_xy)))
        else:
            lb[k] = shortest_path_length(scenario, r.start_xy, r.goal_xy, r.shape, r.size)
    return sorted(members, key=lambda k: (-lb[k], k))


def plan_in_order(team: Team, order, base_cons, *, seed: int, guarded=frozenset(), start_guard: float = 3.0,
                  fixed=None):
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
        cons += rule_constraints(team, r, {**fixed, **plans})
        cons += [start_guard_constraint(sc, q, start_guard) for q in order[pos + 1:] if q in guarded]
        lp = team.plan(r, cons, derive_seed(seed, r))
        if not lp:
            return None, r
        plans[r] = lp
    return plans, None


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


# --------------------------------------------------------------------------- PP
@dataclass(frozen=True)
class PPParams:
    """Parameters of prioritized planning.

    Attributes
    ----------
    low_level : str
        Registered low-level planner (``cbot``, ``rrt``, ...).
    low_level_params : dict
        Its parameters, passed through.
    low_level_time : float
        Seconds per low-level call (capped by the time left).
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
    """

    low_level: str = "cbot"
    low_level_params: dict = field(default_factory=dict)
    low_level_time: float = 5.0
    max_restarts: int = 100
    start_guard: float = 3.0
    quick_order_below: float = 2.0
    small_team: int = 4


class PrioritizedPlanner(Planner):
    """Prioritized planning: robots in turn, each avoiding the ones before it."""

    Params = PPParams

    def _solve(self, scenario: Scenario, *, seed: int, deadline: Deadline) -> Result:
        P: PPParams = self.params
        low = low_level_for(P.low_level, P.low_level_params, len(scenario.robots), P.small_team)
        team = Team(scenario, low, deadline, P.low_level_time)
        N = len(scenario.robots)
        rng = np.random.default_rng(derive_seed(seed, 0x5050))
        order = priority_order(scenario, quick=deadline.remaining() < P.quick_order_below)
        guarded: set[int] = set()
        base = [[] for _ in range(N)]
        restarts = 0
        last = ""
        while True:
            if deadline.expired():
                return team.result(self.name, None, Status.TIMEOUT, "time limit reached" + last,
                                   {"restarts": restarts})
            plans, failed = plan_in_order(team, order, base, seed=derive_seed(seed, restarts), guarded=guarded,
                                          start_guard=P.start_guard)
            if plans is not None:
                full = [plans[k] for k in range(N)]
                left = detect_conflicts(scenario, full, mode="intersect") + rule_conflicts(scenario, full,
                                                                                          team.spec.pairs)
                if not left:
                    return team.result(self.name, full, stats={"restarts": restarts, "order": order})
                failed = left[0].j if left[0].j in plans else left[0].i
                last = f" (conflict left between {left[0].i} and {left[0].j})"
            else:
                last = f" (last failure: robot {scenario.robots[failed].name})"
            if deadline.expired():
                continue
            if restarts >= P.max_restarts:
                return team.result(self.name, None, Status.FAILED, f"no plan after {restarts} restarts" + last,
                                   {"restarts": restarts})
            restarts += 1
            if failed not in guarded:
                guarded.add(failed)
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
