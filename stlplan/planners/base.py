"""What every planner shares: the registry, deadlines, low-level plans, results.

A planner is registered under a name and built from a parameter dataclass::

    @register("cbot", params=CBOTParams)
    class CBOTPlanner(Planner): ...

    planner = make_planner("cbot", window_scale=0.8)
    result = planner.solve(scenario, seed=0, time_limit=10.0)

``solve`` is deterministic for a seed and returns on time: ``timeout`` once
the limit is hit. Single-robot ("low-level") planners also implement
:meth:`LowLevelPlanner.plan` taking time-indexed constraints, which is what
the multi-robot planners compose.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import time
import traceback
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..constraints import ConstraintSet
from ..errors import ScenarioError, StlplanError
from ..result import Result, Status, Trajectory
from ..model import Robot, Scenario
from .spec import reach_ok, spec_constraints

__all__ = [
    "Deadline", "LowLevelPlan", "Planner", "LowLevelPlanner", "register", "make_planner", "meets_reach",
    "planner_names", "planner_info", "trajectory_metrics", "finish_result", "warm_up",
]

_REGISTRY: dict[str, tuple[type, type, str]] = {}


class Deadline:
    """A wall-clock time limit: ``remaining()``, ``expired()``, ``sub(seconds)``."""

    def __init__(self, seconds: float | None, *, parent: "Deadline | None" = None):
        now = time.perf_counter()
        end = now + seconds if seconds is not None else float("inf")
        if parent is not None:
            end = min(end, parent.end)
        self.start, self.end = now, end

    def remaining(self) -> float:
        return self.end - time.perf_counter()

    def expired(self) -> bool:
        return time.perf_counter() >= self.end

    def sub(self, seconds: float | None) -> "Deadline":
        return Deadline(seconds, parent=self)

    def elapsed(self) -> float:
        return time.perf_counter() - self.start


@dataclass
class LowLevelPlan:
    """A single robot's plan: ``status``, states (n, 5) at times t (n,), stats."""

    status: Status
    t: np.ndarray | None = None
    states: np.ndarray | None = None
    stats: dict = field(default_factory=dict)
    message: str = ""

    def __bool__(self) -> bool:
        return self.status == Status.SOLVED

    @property
    def xy(self) -> np.ndarray:
        return self.states[:, :2]

    def path_length(self) -> float:
        d = np.diff(self.states[:, :2], axis=0)
        return float(np.hypot(d[:, 0], d[:, 1]).sum())

    @property
    def arrival(self) -> float:
        return float(self.t[-1])


_PARAM_TYPES = {"bool": (bool, np.bool_), "int": (numbers.Integral,), "float": (numbers.Real,), "str": (str,),
                "dict": (dict,), "None": (type(None),)}


def check_param(planner: str, key: str, annotation, value) -> None:
    """A parameter override must have its field's type (``float`` takes ints; ``bool`` is not a number)."""
    text = annotation.__name__ if isinstance(annotation, type) else str(annotation)
    names = [a.strip() for a in text.split("|")]
    if not all(n in _PARAM_TYPES for n in names):
        return  # an annotation this check does not know: left to the planner
    ok = any(isinstance(value, t) and not (isinstance(value, (bool, np.bool_)) and n in ("int", "float"))
             for n in names for t in _PARAM_TYPES[n])
    if not ok:
        raise ValueError(f"{planner}: parameter {key!r} must be {' or '.join(names)}, got {value!r}")


class Planner:
    """Base class: subclasses implement :meth:`_solve` and are registered by name."""

    name: str = "planner"
    Params: type = None

    def __init__(self, params=None, **overrides):
        if params is None:
            params = self.Params() if self.Params is not None else None
        if overrides:
            fields = {f.name: f for f in dataclasses.fields(self.Params)}
            for k, v in overrides.items():
                if k not in fields:
                    raise ValueError(f"{self.name}: unknown parameter {k!r} (known: {', '.join(sorted(fields))})")
                check_param(self.name, k, fields[k].type, v)
            params = dataclasses.replace(params, **overrides)
        self.params = params

    def params_dict(self) -> dict:
        return dataclasses.asdict(self.params) if self.params is not None else {}

    def solve(self, scenario: Scenario, *, seed: int = 0, time_limit: float = 60.0) -> Result:
        """Plan for every robot of ``scenario``; never raises for solver trouble.

        Returns a :class:`Result` whose status is ``solved``, ``failed``,
        ``timeout`` or ``error`` (with the message).
        """
        deadline = Deadline(time_limit)
        try:
            res = self._solve(scenario, seed=seed, deadline=deadline)
        except StlplanError as e:
            res = Result(scenario.name, self.name, Status.INVALID_INPUT if isinstance(e, ScenarioError)
                         else Status.ERROR, message=str(e))
        except MemoryError:
            res = Result(scenario.name, self.name, Status.ERROR, message="out of memory")
        except Exception as e:  # a bug or a solver crash must not kill a sweep
            tb = traceback.extract_tb(e.__traceback__)[-1]
            res = Result(scenario.name, self.name, Status.ERROR,
                         message=f"{type(e).__name__}: {e} (at {tb.filename.split('/')[-1]}:{tb.lineno})")
        res.runtime_s = deadline.elapsed()
        res.planner = self.name
        res.seed = seed
        res.params = self.params_dict()
        if res.status == Status.SOLVED:
            finish_result(scenario, res)
        else:
            res.trajectories = []  # only a solved result carries trajectories
        return res

    def _solve(self, scenario: Scenario, *, seed: int, deadline: Deadline) -> Result:  # pragma: no cover
        raise NotImplementedError


def _is_visit(rb, robot: Robot) -> bool:
    """A ReachBy at a place other than the robot's goal (a waypoint of the spec)."""
    return max(abs(rb.center[0] - robot.goal[0]), abs(rb.center[1] - robot.goal[1])) > 1e-9


_VARIANTS: dict = {}


def _variant(scenario: Scenario, goal_radius: float, horizon: float) -> Scenario:
    """``scenario`` with another goal radius and horizon, one object per variant (so that the
    fields cached per scenario object are built once, not on every replan)."""
    if goal_radius == scenario.goal_radius and horizon == scenario.horizon:
        return scenario
    key = (id(scenario), goal_radius, horizon)
    hit = _VARIANTS.get(key)
    if hit is not None and hit[0] is scenario:
        return hit[1]
    if len(_VARIANTS) > 256:
        _VARIANTS.clear()
    v = dataclasses.replace(scenario, goal_radius=goal_radius, horizon=horizon)
    _VARIANTS[key] = (scenario, v)
    return v


def meets_reach(lp: LowLevelPlan, reach) -> LowLevelPlan:
    """``lp``, or a failed plan when it is a plan that misses one of the ReachBy constraints ``reach``."""
    if lp and reach and not reach_ok(lp, reach):
        return LowLevelPlan(Status.FAILED, stats=lp.stats, message="plan misses a reach-by deadline of the spec")
    return lp


def plan_with_visits(low: "LowLevelPlanner", robot: Robot, scenario: Scenario, constraints: ConstraintSet, *,
                     seed: int = 0, deadline: "Deadline | float | None" = None,
                     warm: LowLevelPlan | None = None) -> LowLevelPlan:
    """Plan ``robot`` with ``low``, visiting the waypoints of its ReachBy constraints in time.

    A ReachBy centred on the robot's goal (a reach-by deadline ``b``) makes
    ``b`` the horizon of the (last) plan; the caller still checks it. One
    centred elsewhere (the spec's ``F[a,b](dist_point(r, x, y) < c)``) is a
    *visit*. Visits are taken in order of their deadlines, each as a leg
    planned by ``low`` to rest inside the waypoint's box (radius 0.9 c) by
    ``b`` (the leg's horizon), starting where and when the previous leg
    stopped, or at ``a`` if that is later (the robot waits at the waypoint).
    The last leg goes to the goal. Each leg's constraints are clipped to the
    times from which the robot rests at the leg's start (before, it was on
    an earlier leg; the wait at a waypoint is checked). Legs share the
    deadline; the plan is their concatenation (each junction is a rest, as
    at a plan's end). Low-level planners plan to a goal and do not read
    ReachBy themselves; without visits this is ``low.plan`` (with the
    deadline's horizon).
    """
    visits = sorted((rb for rb in constraints.reach if _is_visit(rb, robot)), key=lambda rb: (rb.t_e, rb.t_s))
    # a reach-by deadline at the goal is the last leg's horizon (arriving earlier, the robot stays)
    by = min([rb.t_e for rb in constraints.reach if not _is_visit(rb, robot)] + [scenario.horizon])
    if not visits:
        return low.plan(robot, _variant(scenario, scenario.goal_radius, by), constraints, seed=seed,
                        deadline=deadline, warm=warm)
    deadline = deadline if isinstance(deadline, Deadline) else Deadline(deadline)
    dt = scenario.dt
    legs = [(rb.center, 0.9 * rb.radius, rb) for rb in visits] + [(tuple(robot.goal), scenario.goal_radius, None)]
    t_start, start = robot.start_time, tuple(robot.start) + ((0.0,) if len(robot.start) == 2 else ())
    t_here = 0.0  # since when the robot rests at the leg's start (the previous leg's arrival)
    states, stats = None, {}  # the plan so far, ending at rest where the next leg starts
    for k, (center, radius, rb) in enumerate(legs):
        leg = dataclasses.replace(robot, start=start, goal=(float(center[0]), float(center[1])), start_time=t_start)
        sc = _variant(scenario, float(radius), min(scenario.horizon, rb.t_e)) if rb is not None else \
            _variant(scenario, scenario.goal_radius, by)
        items = [dataclasses.replace(c, t_s=max(c.t_s, t_here)) for c in constraints.items if c.t_e >= t_here]
        budget = deadline.sub(deadline.remaining() / (len(legs) - k))
        lp = low.plan(leg, sc, ConstraintSet(items), seed=seed + 104729 * k, deadline=budget)
        for key, v in lp.stats.items():
            if isinstance(v, (int, float)) and not isinstance(v, bool):
                stats[key] = stats.get(key, 0) + v
        if not lp:
            where = f"waypoint {k + 1} of {len(visits)}" if rb is not None else "the goal after the waypoints"
            return LowLevelPlan(lp.status, stats=stats, message=f"leg to {where}: {lp.message or lp.status.value}")
        # the leg holds at its start until t_start; up to the previous leg's arrival that stretch
        # is the previous leg itself, after it the robot waits at the waypoint
        states = lp.states if states is None else np.concatenate([states, lp.states[len(states):]])
        if rb is not None:
            if lp.arrival > rb.t_e + 1e-9:
                return LowLevelPlan(Status.FAILED, stats=stats,
                                    message=f"waypoint {k + 1} of {len(visits)} reached at {lp.arrival:.1f} s, after "
                                            f"its deadline {rb.t_e:g} s")
            end = lp.states[-1]
            t_here = lp.arrival
            t_start = max(lp.arrival, math.ceil(rb.t_s / dt - 1e-9) * dt)
            start = (float(end[0]), float(end[1]), float(end[2]))
    return LowLevelPlan(Status.SOLVED, dt * np.arange(len(states)), states, stats=stats)


class LowLevelPlanner(Planner):
    """A single-robot planner usable under time-indexed constraints.

    On a multi-robot scenario, :meth:`solve` plans each robot alone, ignoring
    the others (the result's message says so), dividing the time limit; the
    parts of the scenario's ``spec`` that the multi-robot planners enforce
    (:func:`stlplan.planners.spec.spec_constraints`) are enforced here
    too, the rest reported as monitored only.
    """

    def plan(self, robot: Robot, scenario: Scenario, constraints: ConstraintSet | None = None, *,
             seed: int = 0, deadline: Deadline | float | None = None,
             warm: LowLevelPlan | None = None) -> LowLevelPlan:  # pragma: no cover
        """Plan ``robot`` under ``constraints``; ``warm`` is a previous plan of it that a
        planner may reuse (keep it if still valid, replan only its tail); others ignore it."""
        raise NotImplementedError

    def _solve(self, scenario: Scenario, *, seed: int, deadline: Deadline) -> Result:
        spec = spec_constraints(scenario)
        trajs, stats = [], {}
        n = len(scenario.robots)
        for i, r in enumerate(scenario.robots):
            share = deadline.sub(deadline.remaining() / (n - i))
            cs = ConstraintSet(list(spec.avoid[i]), list(spec.reach[i]))
            lp = meets_reach(plan_with_visits(self, r, scenario, cs, seed=seed + 7919 * i, deadline=share),
                             spec.reach[i])
            for k, v in lp.stats.items():
                if isinstance(v, (int, float)):
                    stats[k] = stats.get(k, 0) + v
            if not lp:
                status = Status.TIMEOUT if deadline.expired() or lp.status == Status.TIMEOUT else lp.status
                return Result(scenario.name, self.name, status, message=f"{r.name}: {lp.message or lp.status.value}",
                              stats=stats)
            trajs.append(Trajectory.for_robot(r, lp.t, lp.states))
        msg = "; ".join(m for m in ("each robot planned alone, ignoring the other robots" if n > 1 else "",
                                    spec.message()) if m)
        return Result(scenario.name, self.name, Status.SOLVED, trajs, message=msg, stats=stats)


def warm_up() -> float:
    """Load the compiled kernels (:func:`stlplan.kernels.load`; without the compiled module numba
    compiles them) and import what the planners use on first call, with a tiny plan, so that timed
    solves measure planning, not one-time start-up. Returns the seconds it took."""
    t0 = time.perf_counter()
    from .. import kernels
    from ..scenario import scenario_from_dict

    kernels.load()
    sc = scenario_from_dict({"format": "stlplan.scenario/1", "name": "warm-up", "bounds": [0, 0, 4, 4],
                             "obstacles": [{"type": "box", "center": [2, 2], "size": [0.4, 0.4]}],
                             "robots": [{"name": "a", "start": [0.5, 0.5, 0], "goal": [3.5, 3.5]}]})
    # the lead's imports, both walks and a restricted sweep
    from ..constraints import ConstraintSet, MovingFootprint
    from ..costtogo import CostToGo
    from ..guide import SpaceTimeLead

    r = sc.robots[0]
    cons = ConstraintSet([MovingFootprint("b", np.array([0.0, 4.0]), np.array([[3.5, 0.5], [0.5, 3.5]]), "box",
                                          0.2, 0.0, math.inf, 0.1)])
    for shape in ("early", "short"):
        SpaceTimeLead.build(sc, r, cons, r.start_xy, 0.0, field=CostToGo.for_robot(sc, r), need=0.1, v_max=1.0,
                            shape=shape, retreat=0.05)
    # the rollout checks' clearance and the GP's fixed-hyperparameter fit, which the tiny plan below need not reach
    from ..geometry import World
    from ..gp import fit_many

    cons.clearance_grid(np.zeros((1, 3, 2)), 0.1 * np.arange(3), "box", 0.2, dt=0.1)
    World(sc).clearance(np.zeros((2, 2)), "box", 0.2, cap=1.0)
    Z = np.array([[0.0, 0.0], [0.5, -0.5], [-0.5, 0.5]])
    for opt in (None, "bfgs"):
        fit_many(Z, np.column_stack([Z[:, 0], Z[:, 1]]), Z, np.zeros((2, 4)), optimize=opt)
    make_planner("cbot").plan(sc.robots[0], sc, seed=0, deadline=2.0)
    return time.perf_counter() - t0


def register(name: str, *, params: type | None = None, summary: str = "") -> Callable[[type], type]:
    """Class decorator: make a planner available as ``name``."""

    def deco(cls):
        cls.name = name
        if params is not None:
            cls.Params = params
        _REGISTRY[name] = (cls, cls.Params, summary or (cls.__doc__ or "").strip().splitlines()[0])
        return cls

    return deco


def _load_all() -> None:
    from . import _all  # noqa: F401  (importing registers every planner)


def make_planner(name: str, **params) -> Planner:
    """Build a registered planner with parameter overrides by name."""
    _load_all()
    if name not in _REGISTRY:
        raise ValueError(f"planner: unknown {name!r} (known: {', '.join(sorted(_REGISTRY))})")
    cls = _REGISTRY[name][0]
    return cls(**params)


def planner_names() -> list[str]:
    _load_all()
    return sorted(_REGISTRY)


def planner_info() -> list[tuple[str, str]]:
    _load_all()
    return [(n, _REGISTRY[n][2]) for n in sorted(_REGISTRY)]


def trajectory_metrics(scenario: Scenario, trajectories: list[Trajectory]) -> dict:
    """Path lengths, makespan, sum of costs (arrival times) of a plan."""
    pl = {tr.robot: tr.path_length() for tr in trajectories}
    arr = {tr.robot: tr.duration for tr in trajectories}
    return {"path_length": pl, "path_length_total": float(sum(pl.values())),
            "makespan": float(max(arr.values(), default=0.0)), "sum_of_costs": float(sum(arr.values())),
            "arrival": arr}


def finish_result(scenario: Scenario, res: Result) -> Result:
    """Fill the metrics of a solved result (robustness of the mission included).

    A plan whose mission robustness cannot be computed (a spec the signals
    cannot evaluate, e.g. an unknown signal in a scenario built in code,
    which skipped the loader's check) is not a solution: the result becomes
    ``error``, without trajectories, the reason in its message.
    """
    before = dict(res.metrics)
    res.metrics.update(trajectory_metrics(scenario, res.trajectories))
    try:
        from ..mission import mission_robustness

        res.metrics["robustness"] = float(mission_robustness(scenario, res.trajectories))
    except StlplanError as e:
        res.status = Status.ERROR
        res.trajectories = []  # only a solved result carries trajectories
        res.metrics = before
        res.message = (res.message + "; " if res.message else "") + \
            f"the plan's mission robustness cannot be computed, so it is not a solution: {e}"
    return res
