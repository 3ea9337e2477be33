"""Executed runs (``stlplan simulate``'s ``stlplan.simruns/1`` files) as the viewer reads them.

The viewer needs little of such a file and reads it leniently: a JSON
object with ``"format": "stlplan.simruns/1"`` and a list ``"runs"``; each run
may hold ``"trajectories": {robot_name: {"t": [...], "x": [...], "y":
[...]}}``, the executed positions (runs without trajectories, and robots the
scenario lacks, are skipped); a top-level ``"result"`` may name the result
file the runs executed. Every other key is ignored.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ParameterError

__all__ = ["RUNS_FORMAT", "SimRuns", "load_runs", "runs_from_dict", "decimate"]

#: The format name the viewer accepts (any ``stlplan.simruns/1`` document).
RUNS_FORMAT = "stlplan.simruns/1"


@dataclass
class SimRuns:
    """The executed trajectories of one runs file.

    Attributes
    ----------
    source : str
        The file it came from (for messages).
    result : str or None
        The result file the runs executed, as the file names it.
    runs : list of dict
        One per run with trajectories: ``{robot name: (t, x, y)}``, arrays of shape (m,) [s, m, m].
    total : int
        Runs in the file, with or without trajectories.
    """

    source: str
    result: str | None = None
    runs: list = field(default_factory=list)
    total: int = 0


def _err(source: str, msg: str) -> ParameterError:
    return ParameterError(f"runs: {source}: {msg}")


def runs_from_dict(doc, source: str = "<runs>") -> SimRuns:
    """Read a ``stlplan.simruns/1`` document (see the module docstring).

    Raises
    ------
    ParameterError
        Not an object of that format, no ``runs`` list, or a trajectory whose ``t``, ``x``, ``y`` are not
        equally long lists of finite numbers with ``t`` increasing.
    """
    if not isinstance(doc, dict):
        raise _err(source, f"expected a JSON object of format {RUNS_FORMAT!r}")
    fmt = doc.get("format")
    if fmt != RUNS_FORMAT:
        raise _err(source, f"format is {fmt!r}, expected {RUNS_FORMAT!r}")
    runs = doc.get("runs")
    if not isinstance(runs, list):
        raise _err(source, "'runs' must be a list")
    res = doc.get("result")
    out = SimRuns(source=source, result=res if isinstance(res, str) else None, total=len(runs))
    for k, run in enumerate(runs):
        trajs = run.get("trajectories") if isinstance(run, dict) else None
        if not isinstance(trajs, dict) or not trajs:
            continue
        one = {}
        for name, tr in trajs.items():
            if not isinstance(tr, dict):
                raise _err(source, f"runs[{k}].trajectories[{name!r}]: must be an object with t, x, y")
            try:
                t, x, y = (np.asarray(tr[key], dtype=float) for key in ("t", "x", "y"))
            except (KeyError, TypeError, ValueError):
                raise _err(source, f"runs[{k}].trajectories[{name!r}]: needs lists of numbers t, x, y") from None
            if not (t.ndim == x.ndim == y.ndim == 1 and len(t) == len(x) == len(y) and len(t)):
                raise _err(source, f"runs[{k}].trajectories[{name!r}]: t, x, y must be equally long, non-empty")
            if not (np.isfinite(t).all() and np.isfinite(x).all() and np.isfinite(y).all()):
                raise _err(source, f"runs[{k}].trajectories[{name!r}]: values must be finite")
            if len(t) > 1 and not (np.diff(t) > 0).all():
                raise _err(source, f"runs[{k}].trajectories[{name!r}]: t must increase")
            one[str(name)] = (t, x, y)
        out.runs.append(one)
    return out


def load_runs(path: str | Path) -> SimRuns:
    """Read a runs file; :class:`ParameterError` (one line naming the file) when it cannot be used."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except OSError as e:
        raise _err(str(p), f"cannot read: {e.strerror or e}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise _err(str(p), f"not valid JSON: {str(e).splitlines()[0]}") from None
    return runs_from_dict(doc, str(p))


def decimate(t: np.ndarray, x: np.ndarray, y: np.ndarray, step: float) -> tuple:
    """The first sample in each ``step`` seconds (and the last sample): a faint trail needs no more."""
    if len(t) <= 2 or not step > 0 or not math.isfinite(step):
        return t, x, y
    bins = np.floor((t - t[0]) / step).astype(np.int64)
    keep = np.unique(np.r_[np.flatnonzero(np.r_[True, bins[1:] != bins[:-1]]), len(t) - 1])
    return t[keep], x[keep], y[keep]
