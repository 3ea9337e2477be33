"""The interactive HTML viewer: one self-contained page per scenario and its plans (``stlplan view``).

:func:`write_html` writes a single HTML file that works offline (the data,
the script and the styles inline; the page makes no network request): a
time slider with play/pause and speed; per result a map (a ``<canvas>``:
bounds, obstacles, moving obstacles where they are at the slider's time,
the spec's regions, each robot's footprint, heading, name and trail, the
whole plan faint, and executed runs from ``stlplan simulate`` as faint
trails with their positions at the slider's time) and, below it, each
robot's speed and turn rate, the pairwise minimum clearance and the
mission's safety robustness over time (:mod:`stlplan.view.series`,
computed here with the verifier's and the STL engine's pieces, not in the
page) with the current time marked; hovering a robot shows its state
``(x, y, theta, v, omega)`` and its clearance to the robots and obstacles.
Several results (``stlcbot`` and ``stlcbot+smooth``) sit side by side on
one slider.

The page answers scripts too (the browser tests use it):
``window.stlplanView.state()`` gives the time and, per panel, every robot's
drawn position and state; ``frameStats()`` the draw times of the frames so
far (``performance.now()`` around each draw).

Examples
--------
>>> from stlplan.view import write_html                              # doctest: +SKIP
>>> write_html(sc, [res, res_smooth], "plan.html", labels=["stlcbot", "smoothed"])  # doctest: +SKIP
{'path': 'plan.html', 'bytes': 308562, 'results': 2, 'robots': 12, 'runs': 0}
"""

from __future__ import annotations

from pathlib import Path

from ..errors import ParameterError
from ..model import Scenario
from ..result import Result
from .page import MAX_SERIES, UNITS, VIEW_FORMAT, _match_runs, render_html, view_data
from .runs import RUNS_FORMAT, SimRuns, load_runs, runs_from_dict
from .series import PlanSeries, plan_series

__all__ = ["write_html", "view_html", "load_runs", "runs_from_dict", "SimRuns", "plan_series", "PlanSeries",
           "VIEW_FORMAT", "RUNS_FORMAT", "UNITS", "MAX_SERIES"]


def _labels(results: list[Result], names: list[str], labels) -> list[str]:
    if labels is None:
        base = [res.planner or Path(n).stem for res, n in zip(results, names)]
        out = []
        for k, b in enumerate(base):
            out.append(b if base.count(b) == 1 else f"{b} ({Path(names[k]).name})")
        return out
    if isinstance(labels, str) or len(labels) != len(results) or not all(isinstance(x, str) for x in labels):
        raise ParameterError(f"labels: one text per result ({len(results)}), got {labels!r}")
    return list(labels)


def view_html(scenario: Scenario, results, *, runs=None, labels=None, verify: bool = False,
              max_runs: int = 50) -> str:
    """The viewer's HTML document as text (see :func:`write_html` for the arguments)."""
    return render_html(_build(scenario, results, runs, labels, verify, max_runs))


def _build(scenario, results, runs, labels, verify, max_runs) -> dict:
    if not isinstance(scenario, Scenario):
        raise ParameterError(f"scenario: must be a stlplan Scenario, got {type(scenario).__name__}")
    if isinstance(results, (Result, str, Path)):
        results = [results]
    results = list(results)
    if not results:
        raise ParameterError("results: give at least one result")
    from ..result import load_result

    loaded, names, paths = [], [], []
    for k, r in enumerate(results):
        if isinstance(r, (str, Path)):
            loaded.append(load_result(r))
            names.append(f"result {r}")
            paths.append(str(r))
        elif isinstance(r, Result):
            loaded.append(r)
            names.append(f"result {k + 1} ({r.planner or 'no planner'})")
            paths.append(None)
        else:
            raise ParameterError(f"results[{k}]: must be a Result or a result file, got {type(r).__name__}")
    if isinstance(max_runs, bool) or not isinstance(max_runs, int) or max_runs < 0:
        raise ParameterError(f"max_runs: must be an integer >= 0, got {max_runs!r}")
    sims = []
    for k, r in enumerate([] if runs is None else ([runs] if isinstance(runs, (str, Path, SimRuns)) else runs)):
        if isinstance(r, SimRuns):
            sims.append(r)
        elif isinstance(r, (str, Path)):
            sims.append(load_runs(r))
        else:
            raise ParameterError(f"runs[{k}]: must be a runs file or SimRuns, got {type(r).__name__}")
    per_result = _match_runs(sims, paths)
    return view_data(scenario, loaded, names=names, labels=_labels(loaded, names, labels), runs=per_result,
                     verify_plans=bool(verify), max_runs=max_runs)


def write_html(scenario: Scenario, results, path: str | Path, *, runs=None, labels=None, verify: bool = False,
               max_runs: int = 50) -> dict:
    """Write the viewer page for ``results`` of ``scenario`` to ``path``, atomically.

    Parameters
    ----------
    scenario : Scenario
    results : Result, result file, or a list of them
        Solved results of ``scenario`` (one panel each, side by side on one slider); a file name is
        loaded with :func:`stlplan.result.load_result` and named in error messages.
    path : str or Path
        The HTML file to write (a temporary file renamed into place: nothing half-written on error).
    runs : runs file, SimRuns, or a list of them, optional
        Executed runs (``stlplan.simruns/1``), drawn as faint trails around the result their file
        names (``"result"``), else around the first.
    labels : list of str, optional
        Panel titles (default: each result's planner, the file name added where two share one).
    verify : bool
        Show the independent verifier's verdict on each plan (default False: :func:`stlplan.verify.verify`
        takes 0.4 s of the 0.5 s a 12-robot forest plan needs; ``stlplan verify`` gives it too).
    max_runs : int
        Most executed runs drawn per result (default 50; the first ones of the files).

    Returns
    -------
    dict
        ``path``, ``bytes``, ``results``, ``robots``, ``runs`` (executed runs drawn).

    Raises
    ------
    ResultError
        A result that is not solved (no trajectories), lacks a robot, or is for another scenario.
    ParameterError
        Bad arguments or an unusable runs file (one line, naming it).
    """
    from ..jsonio import write_bytes_atomic

    p = Path(path)
    if p.is_dir():
        raise ParameterError(f"path: {p}: is a directory (give a file name)")
    doc = _build(scenario, results, runs, labels, verify, max_runs)
    data = render_html(doc).encode("utf-8")
    write_bytes_atomic(p, data)
    drawn = sum(len(panel["runs"]["runs"]) for panel in doc["results"] if panel["runs"])
    return {"path": str(p), "bytes": len(data), "results": len(doc["results"]), "robots": scenario.n_robots,
            "runs": drawn}
