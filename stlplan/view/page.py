"""The viewer's page: the data it embeds (quantized arrays) and the HTML around it.

:func:`view_data` turns a scenario, its results and executed runs into one
JSON-ready dict; :func:`render_html` puts it, the script and the styles
(``page.html``, ``page.js``, ``page.css``, package data) into one
self-contained document.

Quantization (decision 031): every array is stored as integers in a fixed
unit, ``round(value / unit)``, trajectories as differences of consecutive
integers (small numbers, few characters; the page adds them up again, so
the quantized values come back exactly):

==========================  =========  ==========================================
what                        unit       worst error
==========================  =========  ==========================================
time ``t``                  1 ms       0.5 ms (plan times are multiples of dt)
position ``x``, ``y``       1 mm       0.5 mm
heading ``theta``           1 mrad     0.5 mrad (unwrapped, so interpolation works)
speed ``v``                 1 mm/s     0.5 mm/s
turn rate ``omega``         1 mrad/s   0.5 mrad/s
clearances, robustness      1 mm       0.5 mm (absolute, not differences; null = none)
executed runs ``x``, ``y``  1 cm       5 mm, one sample per 0.2 s (faint trails)
==========================  =========  ==========================================

Plan trajectories keep every sample (positions on the page are the result
file's within a millimetre at any time); the series are on the mission's
grid ``k * dt``, and a grid of more than :data:`MAX_SERIES` steps is cut into
blocks of equal length, each stored as its minimum (a dip is never hidden).
"""

from __future__ import annotations

import html
import json
import math
import warnings
from importlib import resources
from pathlib import Path

import numpy as np

from ..colors import robot_colors, to_hex
from ..errors import ResultError
from ..model import BoxObstacle, CircleObstacle, Scenario
from ..result import Result, Status, check_result_matches
from .runs import SimRuns, decimate
from .series import plan_series

__all__ = ["VIEW_FORMAT", "UNITS", "MAX_SERIES", "view_data", "render_html"]

#: The name of the embedded data's format.
VIEW_FORMAT = "stlplan.view/1"

#: The unit of each quantized quantity (value = integer * unit).
UNITS = {"t": 1e-3, "pos": 1e-3, "theta": 1e-3, "v": 1e-3, "omega": 1e-3, "series": 1e-3, "runs": 1e-2}

#: Most steps of a plotted series before it is stored as block minima.
MAX_SERIES = 4000

#: Executed runs: seconds between the samples kept.
RUN_STEP = 0.2


def _q(a, unit: float) -> np.ndarray:
    return np.rint(np.asarray(a, dtype=float) / unit).astype(np.int64)


def _delta(a, unit: float) -> list:
    """Integers in ``unit``, as differences (the first one absolute)."""
    q = _q(a, unit)
    return np.diff(q, prepend=0).tolist() if len(q) else []


def _abs(a, unit: float) -> list:
    """Integers in ``unit``, ``None`` where the value is not finite."""
    a = np.asarray(a, dtype=float)
    ok = np.isfinite(a)
    q = np.where(ok, np.rint(np.where(ok, a, 0.0) / unit), 0.0).astype(np.int64).tolist()
    if ok.all():
        return q
    return [v if f else None for v, f in zip(q, ok.tolist())]


def _blocks_min(a: np.ndarray, size: int) -> np.ndarray:
    """Minimum over consecutive blocks of ``size`` samples along the last axis."""
    if size <= 1:
        return a
    starts = np.arange(0, a.shape[-1], size)
    return np.minimum.reduceat(a, starts, axis=-1)


def _r(v: float, nd: int = 6):
    v = float(v)
    return round(v, nd) if math.isfinite(v) else None


def _shape_dict(o) -> dict:
    if isinstance(o, BoxObstacle):
        return {"type": "box", "lo": [_r(v) for v in o.lo], "hi": [_r(v) for v in o.hi]}
    if isinstance(o, CircleObstacle):
        return {"type": "circle", "c": [_r(v) for v in o.center], "r": _r(o.radius)}
    return {"type": "polygon", "v": [[_r(a), _r(b)] for a, b in o.vertices()]}


def _scenario_data(sc: Scenario) -> dict:
    from ..regions import spec_regions

    names = [r.name for r in sc.robots]
    index = {n: i for i, n in enumerate(names)}
    regions = []
    for reg in spec_regions(sc.spec, goals={r.name: r.goal_xy for r in sc.robots}):
        regions.append({"kind": reg.kind, "box": [_r(v) for v in reg.box], "a": _r(reg.a), "b": _r(reg.b),
                        "robots": [index[n] for n in reg.robots if n in index], "label": reg.label(names)})
    colors = [to_hex(c) for c in robot_colors(sc.n_robots)]
    return {
        "name": sc.name, "bounds": [_r(v) for v in sc.bounds], "dt": sc.dt, "horizon": sc.horizon,
        "goal_radius": sc.goal_radius, "epsilon": sc.epsilon, "spec": sc.spec,
        "obstacles": [_shape_dict(o) for o in sc.obstacles],
        "moving": [{"shape": _shape_dict(d.shape), "times": [_r(t) for t in d.times],
                    "points": [[_r(a), _r(b)] for a, b in d.points]} for d in sc.dynamic_obstacles],
        "regions": regions,
        "robots": [{"name": r.name, "shape": r.shape, "size": r.size, "start": [_r(v) for v in r.start],
                    "goal": [_r(v) for v in r.goal], "color": c, "model": r.dynamics.model}
                   for r, c in zip(sc.robots, colors)],
    }


def _check_viewable(sc: Scenario, res: Result, name: str) -> None:
    if res.status != Status.SOLVED or not res.trajectories:
        raise ResultError(f"{name}: status {res.status.value}, no trajectories to view (only a solved result "
                          f"can be viewed)")
    check_result_matches(sc, res)
    have = {tr.robot for tr in res.trajectories}
    missing = [r.name for r in sc.robots if r.name not in have]
    if missing:
        raise ResultError(f"{name}: no trajectory for robot {missing[0]!r} (a solved result has one per robot)")


def _robot_data(tr) -> dict:
    d = {"model": tr.model, "t": _delta(tr.t, UNITS["t"]), "x": _delta(tr.x, UNITS["pos"]),
         "y": _delta(tr.y, UNITS["pos"])}
    if tr.model == "unicycle" and tr.theta is not None and tr.v is not None and tr.omega is not None:
        d["theta"] = _delta(np.unwrap(tr.theta), UNITS["theta"])
        d["v"] = _delta(tr.v, UNITS["v"])
        d["omega"] = _delta(tr.omega, UNITS["omega"])
    else:  # straight pieces: the speed of each piece (the last sample: at rest)
        from ..geometry import segment_speeds

        d["v_piece"] = _delta(np.r_[segment_speeds(tr.t, tr.xy), 0.0], UNITS["v"])
    return d


def _series_data(sc: Scenario, res: Result) -> tuple:
    """The plotted series as stored (block minima beyond MAX_SERIES steps), and the full PlanSeries."""
    s = plan_series(sc, res.trajectories)
    block = max(1, -(-s.n // MAX_SERIES))
    u = UNITS["series"]
    out = {"dt": s.dt * block, "n": -(-s.n // block), "block": block,
           "clear_robots": [_abs(row, u) for row in _blocks_min(s.clear_robots, block)],
           "clear_obstacles": [_abs(row, u) for row in _blocks_min(s.clear_obstacles, block)],
           "min_pair": _abs(_blocks_min(s.min_pair, block), u), "safety": _abs(_blocks_min(s.safety, block), u),
           "spec": _abs(_blocks_min(s.spec, block), u) if s.spec is not None else None}
    return out, s


def _runs_data(sc: Scenario, runs: list[SimRuns], max_runs: int) -> dict | None:
    if not runs:
        return None
    index = {r.name: i for i, r in enumerate(sc.robots)}
    kept, total, with_traj = [], 0, 0
    for sr in runs:
        total += sr.total
        with_traj += len(sr.runs)
        for run in sr.runs:
            if len(kept) >= max_runs:
                break
            one = []
            for name, (t, x, y) in run.items():
                if name not in index:
                    continue
                t, x, y = decimate(t, x, y, RUN_STEP)
                one.append([index[name], _delta(t, UNITS["t"]), _delta(x, UNITS["runs"]), _delta(y, UNITS["runs"])])
            if one:
                kept.append(one)
    return {"runs": kept, "with_trajectories": with_traj, "total": total,
            "sources": [Path(sr.source).name for sr in runs]}


def view_data(scenario: Scenario, results: list[Result], *, names: list[str], labels: list[str],
              runs: list[list[SimRuns]] | None = None, verify_plans: bool = True, max_runs: int = 50) -> dict:
    """The page's data for ``results`` (one panel each) of ``scenario``.

    Parameters
    ----------
    scenario : Scenario
    results : list of Result
        Each solved, one trajectory per robot.
    names : list of str
        What each result is called in an error message (its file).
    labels : list of str
        Each panel's title.
    runs : list of list of SimRuns, optional
        Per result, the executed runs drawn around it.
    verify_plans : bool
        Run :func:`stlplan.verify.verify` on each plan and show the verdict.
    max_runs : int
        Most executed runs drawn per result.

    Returns
    -------
    dict
        JSON-ready (``format`` :data:`VIEW_FORMAT`).

    Raises
    ------
    ResultError
        A result that is not solved, lacks a robot or belongs to another scenario (the message names it).
    """
    for res, name in zip(results, names):
        _check_viewable(scenario, res, name)
    order = {r.name: i for i, r in enumerate(scenario.robots)}
    panels = []
    for k, (res, label) in enumerate(zip(results, labels)):
        trs = sorted(res.trajectories, key=lambda tr: order[tr.robot])
        series, s = _series_data(scenario, res)
        verdict = None
        if verify_plans:
            from ..verify import verify

            rep = verify(scenario, res)
            verdict = {"success": bool(rep.success), "problems": [" ".join(p.split()) for p in rep.problems[:3]]}
        total = res.metrics.get("path_length_total")
        if total is None:
            total = sum(tr.path_length() for tr in trs)
        panels.append({
            "label": label, "planner": res.planner, "status": res.status.value, "runtime_s": res.runtime_s,
            "path_length_total": _r(total, 3), "makespan": _r(max(tr.duration for tr in trs), 3),
            "robustness": _r(s.robustness), "safety_min_t": _r(s.safety_min_k * s.dt, 3),
            "verified": verdict, "message": " ".join(res.message.split()),
            "robots": [_robot_data(tr) for tr in trs],
            "series": series,
            "runs": _runs_data(scenario, (runs or [[]] * len(results))[k], max_runs),
        })
    return {"format": VIEW_FORMAT, "units": UNITS, "scenario": _scenario_data(scenario), "results": panels}


def _asset(name: str) -> str:
    return resources.files("stlplan.view").joinpath(name).read_text(encoding="utf-8")


def render_html(data: dict) -> str:
    """One self-contained HTML document: the data as inline JSON, the script and the styles inline."""
    text = json.dumps(data, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    # inside <script>: no "</script>", no "<!--", whatever the names say
    text = text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")
    title = f"{data['scenario']['name']}: " + ", ".join(p["label"] for p in data["results"])
    page = _asset("page.html")
    for key, val in (("{{CSS}}", _asset("page.css")), ("{{JS}}", _asset("page.js")),
                     ("{{TITLE}}", html.escape(title)), ("{{DATA}}", text)):
        page = page.replace(key, val, 1)
    return page


def _match_runs(runs: list[SimRuns], paths: list[str | None]) -> list[list[SimRuns]]:
    """Each runs file to the result it names (by path, then by file name); the first result otherwise."""
    out: list[list[SimRuns]] = [[] for _ in paths]
    for sr in runs:
        k = None
        if sr.result:
            want = Path(sr.result)
            # the result as named: from the current folder, or beside the runs file
            places = {want.resolve(), (Path(sr.source).parent / want).resolve()}
            for i, p in enumerate(paths):
                if p is not None and Path(p).resolve() in places:
                    k = i
                    break
            if k is None:
                hits = [i for i, p in enumerate(paths) if p is not None and Path(p).name == want.name]
                k = hits[0] if len(hits) == 1 else None
        if k is None:
            if len(paths) > 1:
                warnings.warn(f"runs {sr.source}: names no result given here ({sr.result or 'no result key'}); "
                              f"drawn around the first, {paths[0] or 'result 1'}", stacklevel=3)
            k = 0
        out[k].append(sr)
    return out
