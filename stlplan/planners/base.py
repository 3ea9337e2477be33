"""What every planner shares: the planner's life cycle, the single-robot interface, results.

A planner is a class with a parameter dataclass (:mod:`stlplan.planners.params`);
a *registered* planner is such a class plus preset parameters
(:mod:`stlplan.planners.registry`)::

    planner = make_planner("cbot", **{"window.scale": 0.8})
    result = planner.solve(scenario, seed=0, time_limit=10.0)

``solve`` is deterministic for a seed and returns on time (``timeout`` once
the limit is hit); its clock starts after the planner's one-time start-up
(:meth:`Planner.startup`: compiled kernels, imports), which the result
reports as ``stats["startup_s"]``. Single-robot ("low-level") planners also
implement :meth:`LowLevelPlanner.plan` under time-indexed constraints. Both
entry points take the time they may use as ``time_limit``: seconds, or a
:class:`~stlplan.planners.plans.Deadline` (a clock shared with the caller);
inside, planners hand each other Deadlines (``_solve``, ``_plan`` and
``plan_joint`` get ``deadline``). The multi-robot planners compose
low-level ones, which say what they can do through
methods (:meth:`LowLevelPlanner.for_team`, :meth:`~LowLevelPlanner.without_waiting`,
:meth:`~LowLevelPlanner.for_shortening`, :meth:`~LowLevelPlanner.plan_joint`)
instead of being inspected from outside.
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import time
import traceback

import numpy as np

from ..constraints import ConstraintSet
from ..errors import ParameterError, ScenarioError, StlplanError
from ..model import Robot, Scenario
from ..result import Result, Status, Trajectory
from .explain import describe
from .params import apply_overrides
from .plans import Deadline, GroupPlan, LowLevelPlan, Progress, as_deadline, check_seed, check_time_limit, \
    derive_seed
from .spec import spec_constraints
from .visits import meets_reach, plan_with_visits

__all__ = ["Planner", "LowLevelPlanner", "trajectory_metrics", "finish_result"]


# --------------------------------------------------------------------------- planners
#: modules every solve may import on first use: numpy's lazily loaded submodules (``numpy.random`` for the
#: planners' generators, ``numpy.ma``, which ``np.unique`` loads), shapely (polygons, the visibility graph
#: of the lower bounds) and the result's mission metrics
_ALWAYS_IMPORTED = ("numpy.random", "numpy.ma", "shapely", "stlplan.mission")


class Planner:
    """Base class: subclasses set ``Params`` and implement :meth:`_solve`.

    ``Planner(params=None, **overrides)``: ``params`` a ``Params`` instance
    (default: its defaults), ``overrides`` by (dotted) name. ``name`` is the
    registered name it was made under (:func:`stlplan.planners.make_planner`).
    ``explicit`` holds the dotted names set by overrides (a team planner's
    adaptations of its low level never change those).
    """

    name: str = "planner"
    Params: type | None = None
    #: compiled kernels (:mod:`stlplan.kernels`) the planner calls
    kernels: tuple[str, ...] = ()

    def __init__(self, params=None, **overrides):
        if self.Params is None:
            if params is not None or overrides:
                raise ParameterError(f"{self.name}: takes no parameters")
            self.params, self.explicit = None, frozenset()
            return
        if params is None:
            params = self.Params()
        elif not isinstance(params, self.Params):
            raise ParameterError(f"{self.name}: params must be a {self.Params.__name__}, got {type(params).__name__}")
        params, explicit = apply_overrides(self.name, params, overrides)
        self.params, self.explicit = params, frozenset(explicit)

    def params_dict(self) -> dict:
        return dataclasses.asdict(self.params) if self.params is not None else {}

    def with_params(self, **overrides) -> "Planner":
        """A planner of the same kind and name with more overrides (this one unchanged)."""
        new = type(self)(self.params, **overrides)
        new.name = self.name
        new.explicit = self.explicit | new.explicit
        return new

    # ---------------------------------------------------------------- start-up
    def startup_imports(self, scenario: Scenario | None = None) -> tuple[str, ...]:
        """Modules planning ``scenario`` imports on first use, imported by :meth:`startup`; an entry
        ``"module:function"`` also calls the module's ``function()`` (a one-time set-up that does not
        depend on the scenario)."""
        return ()

    def startup(self, scenario: Scenario | None = None) -> float:
        """The one-time start-up before planning ``scenario``: load (or, without the compiled module,
        compile) the kernels and import what planning will import. Returns the seconds it took; nearly
        nothing once done in this process."""
        t0 = time.perf_counter()
        if self.kernels:
            from .. import kernels

            kernels.load(self.kernels)
        for entry in _ALWAYS_IMPORTED + tuple(self.startup_imports(scenario)):
            mod, _, fn = entry.partition(":")
            module = importlib.import_module(mod)
            if fn:
                getattr(module, fn)()
        return time.perf_counter() - t0

    # ---------------------------------------------------------------- solving
    def solve(self, scenario: Scenario, *, seed: int = 0, time_limit: float | Deadline = 60.0,
              progress=None) -> Result:
        """Plan for every robot of ``scenario``; never raises for solver trouble.

        Returns a :class:`Result` whose status is ``solved``, ``failed``,
        ``timeout`` or ``error`` (with the message). ``time_limit``: seconds
        (or ``math.inf``), or a :class:`~stlplan.planners.plans.Deadline` to
        share a clock with the caller; ``runtime_s`` and the time limit count
        planning only, the start-up before it is ``stats["startup_s"]`` (it
        postpones a Deadline given). ``progress``: a callable that gets a
        dict of the solve's progress now and then
        (:class:`~stlplan.planners.plans.Progress`: robots planned, conflicts
        left, constraint-tree nodes); it must return quickly.

        Raises
        ------
        ParameterError
            ``scenario`` is not a Scenario, ``seed`` not a non-negative
            integer, ``time_limit`` not a positive number of seconds or a
            Deadline, ``progress`` not callable.
        """
        if not isinstance(scenario, Scenario):
            raise ParameterError(f"scenario: must be a stlplan Scenario, got {type(scenario).__name__}")
        seed = check_seed(seed)
        given = time_limit if isinstance(time_limit, Deadline) else None
        seconds = None if given is not None else check_time_limit(time_limit)
        if progress is not None and not callable(progress):
            raise ParameterError(f"progress: must be a callable taking one dict, got {progress!r}")
        report = None if progress is None else Progress(progress, phase="start-up", robots=len(scenario.robots),
                                                        planned=0)
        if report is not None:
            report()
        startup_s = self.startup(scenario)
        if given is None:
            deadline = Deadline(seconds)
        else:
            if startup_s > 1e-3:
                given.postpone(startup_s)
            deadline = given.sub(math.inf)  # this solve's own clock (runtime_s), ending with the caller's
        deadline.progress = report
        deadline.report(phase="planning", started=deadline.start, time_limit=deadline.end - deadline.start)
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
        res.stats["startup_s"] = startup_s
        if res.status == Status.SOLVED:
            finish_result(scenario, res)
        else:
            res.trajectories = []  # only a solved result carries trajectories
        return res

    def _solve(self, scenario: Scenario, *, seed: int, deadline: Deadline) -> Result:  # pragma: no cover
        raise NotImplementedError


class LowLevelPlanner(Planner):
    """A single-robot planner usable under time-indexed constraints.

    Subclasses implement :meth:`_plan`. On a multi-robot scenario,
    :meth:`solve` plans each robot alone, ignoring the others (the result's
    message says so), dividing the time limit; the parts of the scenario's
    ``spec`` that the multi-robot planners enforce
    (:func:`stlplan.planners.spec.spec_constraints`) are enforced here too,
    the rest reported as monitored only.
    """

    #: numeric entries of a plan's ``stats`` that a team sums over its low-level calls into its result's
    #: ``stats["low_level_totals"]`` (e.g. ST-GCS's graph sizes and relaxation / rounding seconds), so a
    #: benchmark can report them per call
    team_stats: tuple[str, ...] = ()

    def plan(self, robot: Robot, scenario: Scenario, constraints: ConstraintSet | None = None, *,
             seed: int = 0, time_limit: float | Deadline = 60.0, warm: LowLevelPlan | None = None) -> LowLevelPlan:
        """Plan ``robot`` under ``constraints`` within ``time_limit``.

        ``time_limit``: seconds, or a :class:`~stlplan.planners.plans.Deadline`
        (a multi-robot planner's share of its own), as in :meth:`solve`.
        ``warm`` is a previous plan of the robot that a planner may reuse
        (keep it if still valid, replan only its tail); others ignore it.
        Start-up work this call has to do first (the first call in a
        process) postpones the deadline by its duration.

        Raises
        ------
        ParameterError
            ``robot`` not a Robot, ``scenario`` not a Scenario, ``constraints``
            not a ConstraintSet, ``warm`` not a LowLevelPlan, ``seed`` not a
            non-negative integer, ``time_limit`` not positive seconds or a Deadline.
        """
        if not isinstance(robot, Robot):
            raise ParameterError(f"robot: must be a stlplan Robot (e.g. scenario.robots[0]), got {type(robot).__name__}")
        if not isinstance(scenario, Scenario):
            raise ParameterError(f"scenario: must be a stlplan Scenario, got {type(scenario).__name__}")
        if constraints is not None and not isinstance(constraints, ConstraintSet):
            raise ParameterError(f"constraints: must be a ConstraintSet, got {type(constraints).__name__}")
        if warm is not None and not isinstance(warm, LowLevelPlan):
            raise ParameterError(f"warm: must be a LowLevelPlan, got {type(warm).__name__}")
        seed = check_seed(seed)
        deadline = as_deadline(time_limit)
        spent = self.startup(scenario)
        if spent > 1e-3:
            deadline.postpone(spent)
        return self._plan(robot, scenario, constraints if constraints is not None else ConstraintSet(),
                          seed=int(seed), deadline=deadline, warm=warm)

    def _plan(self, robot: Robot, scenario: Scenario, constraints: ConstraintSet, *, seed: int,
              deadline: Deadline, warm: LowLevelPlan | None) -> LowLevelPlan:  # pragma: no cover
        raise NotImplementedError

    # ---------------------------------------------------------------- what a team may ask of it
    def for_team(self, n_robots: int, small_team: int) -> "LowLevelPlanner":
        """The planner a team of ``n_robots`` uses (teams above ``small_team`` may need other settings);
        default: this one."""
        return self

    def without_waiting(self) -> "LowLevelPlanner":
        """The same planner never answering a warm replan with the warm plan delayed; default: this one."""
        return self

    def for_shortening(self) -> "LowLevelPlanner":
        """The planner of a length-improving pass's calls; default: :meth:`without_waiting`."""
        return self.without_waiting()

    #: whether :meth:`plan_joint` plans a group in its composite state
    plans_jointly: bool = False

    def plan_joint(self, scenario: Scenario, members: list[int], constraints: list[ConstraintSet], *, seed: int,
                   deadline: Deadline) -> GroupPlan:
        """Plan the robots ``members`` together (constraints per member); only when :attr:`plans_jointly`."""
        raise NotImplementedError(f"{self.name} does not plan groups jointly")

    # ---------------------------------------------------------------- a whole scenario
    def _solve(self, scenario: Scenario, *, seed: int, deadline: Deadline) -> Result:
        spec = spec_constraints(scenario)
        trajs, stats = [], {}
        n = len(scenario.robots)
        for i, r in enumerate(scenario.robots):
            share = deadline.sub(deadline.remaining() / (n - i))
            cs = ConstraintSet(list(spec.avoid[i]), list(spec.reach[i]))
            lp = meets_reach(plan_with_visits(self, r, scenario, cs, seed=derive_seed(seed, i), deadline=share),
                             spec.reach[i])
            for k, v in lp.stats.items():
                if isinstance(v, (int, float)):
                    stats[k] = stats.get(k, 0) + v
            if not lp:
                status = Status.TIMEOUT if deadline.expired() or lp.status == Status.TIMEOUT else lp.status
                why = describe(scenario, i, cs, len(spec.avoid[i]), lp, budget_name=None,
                               budget=share.end - share.start, by_budget=False, limit=deadline.end - deadline.start)
                return Result(scenario.name, self.name, status, message=f"{r.name} {why}", stats=stats)
            trajs.append(Trajectory.for_robot(r, lp.t, lp.states))
            deadline.report(planned=i + 1)
        msg = "; ".join(m for m in ("each robot planned alone, ignoring the other robots" if n > 1 else "",
                                    spec.message()) if m)
        return Result(scenario.name, self.name, Status.SOLVED, trajs, message=msg, stats=stats)


# --------------------------------------------------------------------------- results
def trajectory_metrics(scenario: Scenario, trajectories: list[Trajectory]) -> dict:
    """Path lengths, makespan, sum of costs (arrival times) of a plan, and its smoothness: summed over
    the robots whose trajectories carry speeds and turn rates (unicycles), the integrated squared
    angular acceleration ``int (d omega/dt)^2 dt`` [rad^2/s^3] and jerk ``int (d^2 v/dt^2)^2 dt``
    [m^2/s^5], by finite differences of the samples (absent for single-integrator plans)."""
    pl = {tr.robot: tr.path_length() for tr in trajectories}
    arr = {tr.robot: tr.duration for tr in trajectories}
    out = {"path_length": pl, "path_length_total": float(sum(pl.values())),
           "makespan": float(max(arr.values(), default=0.0)), "sum_of_costs": float(sum(arr.values())),
           "arrival": arr}
    alpha2 = jerk2 = 0.0
    smooth = [tr for tr in trajectories if tr.omega is not None and tr.v is not None and len(tr.t) >= 3]
    for tr in smooth:
        h = np.diff(tr.t)
        alpha2 += float(((np.diff(tr.omega) / h) ** 2 * h).sum())
        acc = np.diff(tr.v) / h
        jerk2 += float(((np.diff(acc) / h[1:]) ** 2 * h[1:]).sum())
    if smooth:
        out.update(angular_acceleration_sq=alpha2, jerk_sq=jerk2)
    return out


def finish_result(scenario: Scenario, res: Result) -> Result:
    """Fill the metrics of a solved result (robustness of the mission included).

    A plan whose mission robustness cannot be computed (a spec the signals
    cannot evaluate, e.g. an unknown signal in a scenario built in code,
    which skipped the loader's check) is not a solution: the result becomes
    ``error``, without trajectories, the reason in its message.
    """
    before = dict(res.metrics)
    res.metrics.update(trajectory_metrics(scenario, res.trajectories))
    res.metrics["epsilon"] = float(scenario.epsilon)  # the margin planned with (``solve --epsilon``)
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
