"""Monte-Carlo execution of a plan under bounded disturbances (issue 23; docs/SIMULATE.md).

Each robot follows its planned trajectory with a standard tracking controller at a fine time step
(``dt / substeps``, 0.02 s by default): unicycles with the law of Kanayama et al. (1990), single
integrators with a proportional tracker, both within the robot's bounds. Disturbances: additive
noise on the commanded speed and turn rate, a bounded position-estimate error and a start-time
jitter (:class:`Disturbance`; a scalar bound ``D`` in metres scales all four). Every run is judged
with the shared geometry (:mod:`stlplan.geometry`) and the mission's robustness
(:func:`stlplan.mission.mission_robustness`); over the runs: success probability with a Wilson
interval, tracking-error quantiles, and by bisection the largest ``D`` at which 99 % of the runs
stay collision-free.

Modules
-------
* :mod:`~stlplan.simulate.options`: :class:`Disturbance`, :class:`SimOptions`.
* :mod:`~stlplan.simulate.execute`: the vectorized closed loop (:func:`execute`).
* :mod:`~stlplan.simulate.runs`: records, summary, bisection, the ``stlplan.simruns/1`` document.
* :mod:`~stlplan.simulate.stats`: Wilson intervals, quantiles.

Examples
--------
>>> from stlplan.simulate import Disturbance, SimOptions, simulate
>>> runs = simulate(sc, res, Disturbance.scaled(0.05), SimOptions(runs=200, seed=0))  # doctest: +SKIP
>>> runs.summary["success"]                                                             # doctest: +SKIP
{'p': 0.995, 'k': 199, 'n': 200, 'ci': [0.972, 0.999]}
"""

from .execute import Execution, execute
from .options import Disturbance, SimOptions
from .runs import (FORMAT, SimRuns, find_max_disturbance, runs_document, save_runs, scenario_hash, simulate,
                   simulate_many)
from .stats import proportion, quantiles, wilson_interval

__all__ = ["Disturbance", "SimOptions", "Execution", "execute", "SimRuns", "simulate", "simulate_many", "find_max_disturbance",
           "runs_document", "save_runs", "scenario_hash", "FORMAT", "wilson_interval", "proportion", "quantiles"]
