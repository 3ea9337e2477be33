"""The time series the viewer plots below the map, computed from a plan with the shared pieces.

:func:`plan_series` resamples the plan on the mission's grid ``t_k = k * dt``
(:func:`stlplan.mission.mission_context`, the grid every robustness value of
the project is computed on) and returns, per time step:

* each robot's footprint clearance to the nearest other robot
  (``min_j clear(r, j)``, :func:`stlplan.geometry.pair_clearance`) and to the
  nearest obstacle (``min(dist_obs(r), dist_dyn(r))``: bounds, static and
  moving obstacles, the signals of :mod:`stlplan.trace`);
* the pairwise minimum clearance ``min_{i<j} clear(i, j)``;
* the safety robustness ``mu(t)`` of the paper's STL-KCBS (sec. IV): the
  smallest margin of the mission's safety predicates at ``t``,
  ``min(min_{i<j} clear(i, j) - 2 epsilon, min_r dist_obs(r) - epsilon,
  min_r dist_dyn(r) - epsilon)``; its minimum over ``[0, T]`` is the
  robustness of ``phi_safety`` (:func:`stlplan.mission.safety_formula`);
* the robustness of the scenario's ``spec`` at every step, ``rho(spec, t_k)``
  (:func:`stlplan.stl.robustness.robustness`), when there is one;
* the mission's robustness (a number, :func:`stlplan.mission.mission_robustness`,
  equal to a result's ``metrics["robustness"]``) and the step where ``mu``
  is smallest.

Values are in metres (the spec's robustness in its predicates' units);
``inf`` where a quantity does not exist (one robot has no other robot).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..geometry import pair_clearance
from ..model import Scenario
from ..result import Trajectory

__all__ = ["PlanSeries", "plan_series"]


@dataclass
class PlanSeries:
    """A plan's series on the grid ``t_k = k * dt``, ``k = 0 .. n-1``.

    Attributes
    ----------
    dt : float
        Grid step [s].
    n : int
        Number of steps.
    clear_robots : ndarray, shape (R, n)
        Footprint clearance of each robot (scenario order) to the nearest other robot [m] (``inf`` alone).
    clear_obstacles : ndarray, shape (R, n)
        Footprint clearance to the bounds and the nearest static or moving obstacle [m].
    min_pair : ndarray, shape (n,)
        Smallest clearance between any two robots [m] (``inf`` with one robot).
    safety : ndarray, shape (n,)
        ``mu(t_k)``: the smallest margin of the safety predicates [m].
    spec : ndarray of shape (n,) or None
        ``rho(spec, t_k)``, or None without a spec.
    robustness : float
        The mission's robustness (safety, reachability and spec) at time 0.
    safety_min_k : int
        The step where ``safety`` is smallest within ``[0, horizon]``.
    """

    dt: float
    n: int
    clear_robots: np.ndarray
    clear_obstacles: np.ndarray
    min_pair: np.ndarray
    safety: np.ndarray
    spec: np.ndarray | None
    robustness: float
    safety_min_k: int


def plan_series(scenario: Scenario, trajectories: Sequence[Trajectory]) -> PlanSeries:
    """The series of a plan (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
    trajectories : list of Trajectory
        One per robot of the scenario.

    Returns
    -------
    PlanSeries

    Raises
    ------
    SpecError
        A robot without a trajectory, or a spec that cannot be evaluated.
    """
    from ..mission import mission_context, mission_robustness
    from ..stl.formula import Signal
    from ..stl.parser import parse
    from ..stl.robustness import interval_steps, robustness

    sc = scenario
    ctx = mission_context(sc, trajectories)
    robots = list(sc.robots)
    R, n = len(robots), ctx.n
    P = np.stack([ctx.position(r.name) for r in robots])  # (R, n, 2)
    clear_r = np.full((R, n), np.inf)
    # per robot: its clearance to every later robot, footprints grouped so each call is one array operation
    for i in range(R - 1):
        groups: dict[tuple, list[int]] = {}
        for j in range(i + 1, R):
            groups.setdefault((robots[j].shape, robots[j].size), []).append(j)
        for (shape, size), js in groups.items():
            c = pair_clearance(P[i][None], P[js], robots[i].shape, robots[i].size, shape, size)  # (len(js), n)
            clear_r[i] = np.minimum(clear_r[i], c.min(axis=0))
            clear_r[js] = np.minimum(clear_r[js], c)
    clear_o = np.stack([ctx.resolve(Signal("dist_obs", (r.name,))) for r in robots])
    if sc.dynamic_obstacles:
        clear_o = np.minimum(clear_o, np.stack([ctx.resolve(Signal("dist_dyn", (r.name,))) for r in robots]))
    obs_margin = clear_o.min(axis=0) - sc.epsilon
    min_pair = clear_r.min(axis=0)
    safety = np.minimum(min_pair - 2.0 * sc.epsilon, obs_margin)
    _, K = interval_steps(0.0, sc.horizon, ctx.dt)
    m = int(min(n, K + 1))
    spec = None
    if sc.spec:
        spec = np.asarray(robustness(parse(sc.spec), ctx.resolve, n, ctx.dt), dtype=float)
    rho = mission_robustness(sc, trajectories, context=ctx)
    return PlanSeries(dt=float(ctx.dt), n=int(n), clear_robots=clear_r, clear_obstacles=clear_o, min_pair=min_pair,
                      safety=safety, spec=spec, robustness=float(rho), safety_min_k=int(np.argmin(safety[:m])))

