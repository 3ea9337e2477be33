"""Per-run records, the summary over runs, the bisection for the largest tolerated disturbance, and the
``stlplan.simruns/1`` document (docs/SIMULATE.md)."""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..model import Scenario
from ..result import Result, Trajectory
from .execute import Execution, execute
from .options import Disturbance, SimOptions
from .stats import proportion, quantiles

__all__ = ["FORMAT", "SimRuns", "simulate", "simulate_many", "find_max_disturbance", "scenario_hash", "runs_document",
           "save_runs"]

FORMAT = "stlplan.simruns/1"


@dataclass
class SimRuns:
    """``simulate``'s answer: the per-run records, the summary, and the raw :class:`Execution`."""

    records: list[dict]
    summary: dict
    execution: Execution
    disturbance: Disturbance
    options: SimOptions
    epsilon: float
    find_max: dict | None = field(default=None)


def scenario_hash(sc: Scenario) -> str:
    """SHA-256 of the scenario's canonical JSON (``scenario_to_dict``, sorted keys): which scenario a
    runs file belongs to."""
    from ..jsonio import to_jsonable
    from ..scenario import scenario_to_dict

    text = json.dumps(to_jsonable(scenario_to_dict(sc)), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _robustness(sc: Scenario, ex: Execution) -> np.ndarray:
    """The mission's robustness (:func:`stlplan.mission.mission_robustness`) on each run's executed
    positions on the dt grid: (B,)."""
    from ..mission import mission_robustness

    out = np.empty(ex.positions.shape[0])
    for b in range(len(out)):
        trs = [Trajectory(rb.name, rb.dynamics.model, ex.t, ex.positions[b, i, :, 0], ex.positions[b, i, :, 1])
               for i, rb in enumerate(sc.robots)]
        out[b] = mission_robustness(sc, trs)
    return out


def _finite(x: float):
    return float(x) if math.isfinite(x) else None


def simulate(scenario: Scenario, result: Result, disturbance: Disturbance, options: SimOptions | None = None, *,
             robustness: bool = True) -> SimRuns:
    """Execute ``result``'s plan ``options.runs`` times under ``disturbance`` and judge every run.

    Parameters
    ----------
    scenario : Scenario
        Its ``epsilon`` is the margin judged (use ``scenario.with_epsilon(planned_epsilon(result,
        scenario.epsilon))`` for the margin the plan was made with, as the command line does).
    result : Result
        A solved result.
    disturbance : Disturbance
    options : SimOptions, optional
    robustness : bool
        Compute the mission's robustness of every run (about 2 ms a run for 12 robots).

    Returns
    -------
    SimRuns
        ``records[b]``: ``run``, ``min_pair_clearance`` and ``min_obstacle_clearance`` (m, ``None``
        for none), ``collided`` (a clearance <= 0, touching counts), ``margin_kept`` (pairs > 2
        epsilon and obstacles > epsilon), ``reached`` (per robot), ``all_reached``, ``success``
        (not collided and all reached), ``max_tracking_error`` (m), ``robustness``. ``summary``:
        proportions with Wilson intervals and quantiles (see docs/SIMULATE.md).
    """
    if not isinstance(disturbance, Disturbance):
        raise ParameterError(f"disturbance: must be a Disturbance, got {type(disturbance).__name__}")
    return simulate_many(scenario, result, [disturbance], options, robustness=robustness)[0]


def simulate_many(scenario: Scenario, result: Result, disturbances, options: SimOptions | None = None, *,
                  robustness: bool = True) -> list[SimRuns]:
    """:func:`simulate` at several disturbance levels (one ``tau``) in one vectorized loop, each level
    with the same draws (as separate calls with the same seed would have): a list of SimRuns."""
    opt = options or SimOptions()
    if not isinstance(scenario, Scenario):
        raise ParameterError(f"scenario: must be a stlplan Scenario, got {type(scenario).__name__}")
    if not isinstance(result, Result):
        raise ParameterError(f"result: must be a stlplan Result, got {type(result).__name__}")
    if not isinstance(opt, SimOptions):
        raise ParameterError(f"options: must be SimOptions, got {type(opt).__name__}")
    levels = list(disturbances)
    ex_all = execute(scenario, result, levels, opt)
    return [_judge(scenario, ex_all.runs(i * opt.runs, (i + 1) * opt.runs), d, opt, robustness)
            for i, d in enumerate(levels)]


def _judge(scenario: Scenario, ex: Execution, disturbance: Disturbance, opt: SimOptions, robustness: bool) -> SimRuns:
    eps = float(scenario.epsilon)
    collided = (ex.pair_min <= 0) | (ex.obstacle_min <= 0)
    kept = (ex.pair_min > 2 * eps) & (ex.obstacle_min > eps)
    all_reached = ex.reached.all(axis=1)
    success = ~collided & all_reached
    rob = _robustness(scenario, ex) if robustness else np.full(opt.runs, np.nan)
    names = [rb.name for rb in scenario.robots]
    records = []
    for b in range(opt.runs):
        rec = {"run": b, "min_pair_clearance": _finite(ex.pair_min[b]),
               "min_obstacle_clearance": _finite(ex.obstacle_min[b]), "collided": bool(collided[b]),
               "margin_kept": bool(kept[b]), "reached": {n: bool(ex.reached[b, i]) for i, n in enumerate(names)},
               "all_reached": bool(all_reached[b]), "success": bool(success[b]),
               "max_tracking_error": float(ex.max_tracking_error[b].max()),
               "robustness": _finite(rob[b]) if robustness else None}
        if b < opt.keep_trajectories:
            rec["trajectories"] = {n: {"t": ex.t.tolist(), "x": ex.positions[b, i, :, 0].tolist(),
                                       "y": ex.positions[b, i, :, 1].tolist()} for i, n in enumerate(names)}
        records.append(rec)
    c = opt.confidence
    summary = {
        "runs": opt.runs, "confidence": c, "interval": "wilson",
        "success": proportion(success, c), "collision_free": proportion(~collided, c),
        "margin_kept": proportion(kept, c), "all_reached": proportion(all_reached, c),
        "tracking_error": quantiles(ex.tracking_error),
        "max_tracking_error": quantiles(ex.max_tracking_error.max(axis=1)),
        "min_pair_clearance": quantiles(ex.pair_min), "min_obstacle_clearance": quantiles(ex.obstacle_min),
        "robustness": quantiles(rob) if robustness else {},
        "bound_use": {k: (float(np.nanmax(v)) if np.isfinite(v).any() else None) for k, v in ex.bound_use.items()},
        "fine_step_s": ex.h, "simulated_s": float(ex.t[-1]),
    }
    return SimRuns(records, summary, ex, disturbance, opt, eps)


def find_max_disturbance(scenario: Scenario, result: Result, options: SimOptions | None = None, *,
                         fixed: dict | None = None, tau: float = 0.5, target: float = 0.99,
                         bracket: tuple[float, float] = (0.0, 1.0), tol: float = 0.005,
                         per_round: int = 1) -> dict:
    """The largest scalar bound ``D`` (m, :meth:`Disturbance.scaled`) at which at least ``target`` of
    the runs stay collision-free, by bisection (or its k-ary form).

    Every probe runs ``options.runs`` executions with the same seed (common random numbers: a probe
    scales the same unit draws), so probes compare on equal footing. ``bracket = (lo, hi)``: when
    ``hi`` passes the answer is ``hi`` with ``"at_least": true``; when ``lo`` fails, ``lo`` with
    ``"fails_at_lo": true``. Otherwise ``[lo, hi]`` (lo passes, hi fails) shrinks until ``hi - lo
    <= tol`` and ``lo`` is returned: each round probes ``per_round`` evenly spaced interior points
    at once (one vectorized loop, :func:`simulate_many`; 1: bisection; 7: the interval shrinks
    eightfold a round) and keeps the first failing point and the one before it (the first round
    probes both ends with its interior points). The criterion is
    the observed fraction, not a confidence bound (200 runs at 99 %: at most 2 runs with a collision).

    Returns
    -------
    dict
        ``max_disturbance``, ``first_failing`` (when bracketed), ``target``, ``bracket``, ``tol``,
        ``runs_per_probe``, ``per_round``, ``at_least``, ``fails_at_lo``, ``probes``:
        ``[[D, collision-free fraction], ...]`` in the order run, ``levels``: per probe also the
        success and margin-kept fractions, the tracking error (p95 of the samples, largest), and
        how many runs stayed within epsilon of the plan (``within_eps``) and collided all the same
        (``within_eps_collided``).
    """
    opt = options or SimOptions()
    fixed = dict(fixed or {})
    lo, hi = (float(bracket[0]), float(bracket[1]))
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
        raise ParameterError(f"bracket: must be 0 <= lo < hi, got {bracket!r}")
    if not (isinstance(tol, (int, float)) and tol > 0):
        raise ParameterError(f"tol: must be > 0, got {tol!r}")
    if not (isinstance(target, (int, float)) and 0 < target <= 1):
        raise ParameterError(f"target: must be in (0, 1], got {target!r}")
    if isinstance(per_round, bool) or not isinstance(per_round, int) or per_round < 1:
        raise ParameterError(f"per_round: must be an integer >= 1, got {per_round!r}")
    probes, levels = [], []

    def passing(ds) -> list[bool]:
        runs = simulate_many(scenario, result, [Disturbance.scaled(d, tau=tau, **fixed) for d in ds], opt,
                             robustness=False)
        fr = [r.summary["collision_free"]["p"] for r in runs]
        probes.extend([d, f] for d, f in zip(ds, fr))
        for d, r in zip(ds, runs):
            s = r.summary
            # the paper's claim run by run: a run whose robots all stayed within epsilon of the plan
            within = [rec for rec in r.records if rec["max_tracking_error"] <= r.epsilon]
            levels.append({"d": d, "collision_free": s["collision_free"]["p"], "success": s["success"]["p"],
                           "margin_kept": s["margin_kept"]["p"], "err_p95": s["tracking_error"].get("p95"),
                           "err_max": s["max_tracking_error"].get("max"), "within_eps": len(within),
                           "within_eps_collided": sum(rec["collided"] for rec in within)})
        return [f >= target for f in fr]

    out = {"target": target, "bracket": [lo, hi], "tol": tol, "runs_per_probe": opt.runs, "per_round": per_round,
           "fixed": fixed, "at_least": False, "fails_at_lo": False}
    # the first round: both ends and per_round points between them, in one loop
    m0 = max(1, min(per_round, math.ceil((hi - lo) / tol - 1e-9) - 1))
    ds0 = [lo + (hi - lo) * (i + 1) / (m0 + 1) for i in range(m0)]
    ok0 = passing([lo, *ds0, hi])
    ok_lo, ok_hi = ok0[0], ok0[-1]
    out["levels"] = levels
    if ok_hi and all(ok0):
        out.update(max_disturbance=hi, at_least=True, probes=probes)
        return out
    if not ok_lo:
        out.update(max_disturbance=lo, fails_at_lo=True, probes=probes)
        return out
    first = next(i for i, o in enumerate(ok0) if not o)
    grid0 = [lo, *ds0, hi]
    lo, hi = grid0[first - 1], grid0[first]
    while hi - lo > tol * (1 + 1e-9):  # (binary fractions: 0.6 - 0.56 is a hair above 0.04)
        m = max(1, min(per_round, math.ceil((hi - lo) / tol - 1e-9) - 1))
        ds = [lo + (hi - lo) * (i + 1) / (m + 1) for i in range(m)]
        ok = passing(ds)
        first = next((i for i, o in enumerate(ok) if not o), m)
        lo, hi = (ds[first - 1] if first > 0 else lo), (ds[first] if first < m else hi)
    out.update(max_disturbance=lo, first_failing=hi, probes=probes)
    return out


def runs_document(runs: SimRuns, scenario: Scenario, result: Result, *, result_name: str = "") -> dict:
    """The ``stlplan.simruns/1`` document of ``runs`` (docs/SIMULATE.md)."""
    from ..jsonio import to_jsonable

    d = runs.disturbance.to_dict()
    return to_jsonable({
        "format": FORMAT, "scenario": scenario.name, "scenario_sha256": scenario_hash(scenario),
        "result": result_name, "planner": result.planner, "plan_seed": result.seed, "epsilon": runs.epsilon,
        "options": {**runs.options.to_dict(), "disturbance": d, "fine_step_s": runs.execution.h,
                    "controller": "kanayama1990 (unicycle), proportional (single integrator)"},
        "summary": runs.summary, "find_max": runs.find_max, "runs": runs.records,
    })


def save_runs(doc: dict, path) -> None:
    """Write a runs document atomically (temporary file and rename)."""
    from ..jsonio import write_json_atomic

    write_json_atomic(path, doc)
