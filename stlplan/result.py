"""The result format ``stlplan.result/1``: status enum, trajectories, metrics.

Every planner returns a :class:`Result`; ``bool(result)`` is true only when it
carries a plan (status ``solved``). Whether that plan is a *success* is decided
by :mod:`stlplan.verify` from the raw trajectories alone.
"""

from __future__ import annotations

import enum
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ParameterError, ResultError

__all__ = ["FORMAT", "Status", "Trajectory", "Result", "result_from_dict", "load_result", "save_result",
           "check_result_matches", "planned_epsilon"]

FORMAT = "stlplan.result/1"


class Status(str, enum.Enum):
    SOLVED = "solved"
    FAILED = "failed"
    TIMEOUT = "timeout"
    INVALID_INPUT = "invalid_input"
    ERROR = "error"

    def __str__(self) -> str:
        return self.value


@dataclass
class Trajectory:
    """One robot's sampled trajectory.

    ``t`` (n,) increasing from 0; ``x``, ``y`` (n,); for a unicycle also
    ``theta``, ``v``, ``omega`` (n,). Positions between samples are linear
    interpolations; after the last sample the robot stays put.
    """

    robot: str
    model: str
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray | None = None
    v: np.ndarray | None = None
    omega: np.ndarray | None = None

    def __post_init__(self):
        for k in ("t", "x", "y", "theta", "v", "omega"):
            val = getattr(self, k)
            if val is not None:
                setattr(self, k, np.asarray(val, dtype=float))

    @classmethod
    def from_states(cls, robot: str, t: np.ndarray, states: np.ndarray, model: str = "unicycle") -> "Trajectory":
        """From unicycle states (n, 5) = (x, y, theta, v, omega) or positions (n, 2)."""
        states = np.asarray(states, dtype=float)
        if states.shape[1] >= 5:
            return cls(robot, model, t, states[:, 0], states[:, 1], states[:, 2], states[:, 3], states[:, 4])
        return cls(robot, model, t, states[:, 0], states[:, 1])

    @classmethod
    def for_robot(cls, robot, t: np.ndarray, states: np.ndarray) -> "Trajectory":
        """A planned robot's trajectory in its own model: unicycle states, or a single
        integrator's positions (planned by a unicycle stand-in, :func:`stlplan.dynamics.unicycle_stand_in`)."""
        model = robot.dynamics.model
        states = np.asarray(states, dtype=float)
        return cls.from_states(robot.name, t, states[:, :2] if model != "unicycle" else states, model)

    @property
    def xy(self) -> np.ndarray:
        return np.stack([self.x, self.y], axis=1)

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if len(self.t) else 0.0

    def path_length(self) -> float:
        d = np.diff(self.xy, axis=0)
        return float(np.hypot(d[:, 0], d[:, 1]).sum()) if len(d) else 0.0

    def position_at(self, t) -> np.ndarray:
        """Linear interpolation (held constant after the last sample): (..., 2)."""
        t = np.asarray(t, dtype=float)
        return np.stack([np.interp(t, self.t, self.x), np.interp(t, self.t, self.y)], axis=-1)

    def to_dict(self) -> dict:
        d = {"robot": self.robot, "model": self.model, "t": self.t.tolist(), "x": self.x.tolist(),
             "y": self.y.tolist()}
        for k in ("theta", "v", "omega"):
            val = getattr(self, k)
            if val is not None:
                d[k] = val.tolist()
        return d


@dataclass
class Result:
    """What a planner returns; see FORMATS.md for every field."""

    scenario: str
    planner: str
    status: Status
    trajectories: list[Trajectory] = field(default_factory=list)
    seed: int | None = None
    params: dict = field(default_factory=dict)
    message: str = ""
    runtime_s: float = 0.0
    metrics: dict = field(default_factory=dict)
    stats: dict = field(default_factory=dict)

    def __bool__(self) -> bool:
        return self.status == Status.SOLVED

    def trajectory(self, robot: str) -> Trajectory:
        for tr in self.trajectories:
            if tr.robot == robot:
                return tr
        raise ParameterError(f"robot: result has no trajectory for robot {robot!r}")

    def to_dict(self) -> dict:
        from .jsonio import to_jsonable

        return to_jsonable({
            "format": FORMAT, "scenario": self.scenario, "planner": self.planner, "params": self.params,
            "seed": self.seed, "status": self.status.value, "message": self.message,
            "runtime_s": self.runtime_s, "trajectories": [tr.to_dict() for tr in self.trajectories],
            "metrics": self.metrics, "stats": self.stats,
        })


def planned_epsilon(result: Result, default: float) -> float:
    """The margin ``epsilon`` (m) a result was planned with: its ``metrics["epsilon"]`` (every solved
    result records it, ``stlplan solve --epsilon`` sets it), else ``default`` (the scenario's, for a
    result written before the field existed or by another tool)."""
    v = result.metrics.get("epsilon") if isinstance(result.metrics, dict) else None
    if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0:
        return float(v)
    return float(default)


def check_result_matches(scenario, result: Result) -> None:
    """Raise :class:`ResultError` (one line, both names) when ``result`` is not a result for ``scenario``:
    it names another scenario, or a robot the scenario lacks. ``verify``, ``plot`` and ``animate``
    refuse such a pair the same way (exit 2)."""
    if result.scenario and result.scenario != scenario.name:
        raise ResultError(f"scenario: the result is for scenario {result.scenario!r}, not {scenario.name!r} "
                          f"(the scenario file's name)")
    names = {r.name for r in scenario.robots}
    for tr in result.trajectories:
        if tr.robot not in names:
            raise ResultError(f"trajectories: robot {tr.robot!r} is not in scenario {scenario.name!r} "
                              f"(robots: {', '.join(sorted(names))})")


def _rerr(path: str, msg: str) -> ResultError:
    return ResultError(f"{path}: {msg}")


def result_from_dict(doc: Any) -> Result:
    """Parse a result document; raises :class:`ResultError` naming the field."""
    if not isinstance(doc, dict):
        raise _rerr("result", "must be an object")
    if doc.get("format") != FORMAT:
        raise _rerr("format", f"must be {FORMAT!r}, got {doc.get('format')!r}")
    try:
        status = Status(doc.get("status"))
    except ValueError:
        raise _rerr("status", f"must be one of {[s.value for s in Status]}, got {doc.get('status')!r}") from None
    trajs = []
    raw = doc.get("trajectories") or []
    if not isinstance(raw, list):
        raise _rerr("trajectories", "must be a list")
    for i, tr in enumerate(raw):
        p = f"trajectories[{i}]"
        if not isinstance(tr, dict):
            raise _rerr(p, "must be an object")
        if not isinstance(tr.get("robot"), str):
            raise _rerr(f"{p}.robot", "must be a robot name")
        model = tr.get("model", "unicycle")
        if model not in ("unicycle", "single_integrator"):
            raise _rerr(f"{p}.model", f"must be 'unicycle' or 'single_integrator', got {model!r}")
        arrs = {}
        keys = ("t", "x", "y", "theta", "v", "omega")
        for k in keys:
            if k not in tr or tr[k] is None:
                if k in ("t", "x", "y") or model == "unicycle":
                    raise _rerr(f"{p}.{k}", "is required" + (" for a unicycle trajectory" if k not in ("t", "x", "y") else ""))
                continue
            v = tr[k]
            if not isinstance(v, list) or not all(isinstance(e, (int, float)) and not isinstance(e, bool) for e in v):
                raise _rerr(f"{p}.{k}", "must be a list of numbers")
            a = np.asarray(v, dtype=float)
            if not np.all(np.isfinite(a)):
                raise _rerr(f"{p}.{k}", "must be finite")
            arrs[k] = a
        n = len(arrs["t"])
        if n == 0:
            raise _rerr(f"{p}.t", "must have at least one sample")
        for k, a in arrs.items():
            if len(a) != n:
                raise _rerr(f"{p}.{k}", f"has {len(a)} samples, t has {n}")
        if abs(arrs["t"][0]) > 1e-9:
            raise _rerr(f"{p}.t", "must start at 0")
        if n > 1 and not np.all(np.diff(arrs["t"]) > 0):
            raise _rerr(f"{p}.t", "must be strictly increasing")
        trajs.append(Trajectory(tr["robot"], model, **arrs))
    rt = doc.get("runtime_s", 0.0)
    if not isinstance(rt, (int, float)) or isinstance(rt, bool) or not math.isfinite(rt):
        raise _rerr("runtime_s", "must be a number")
    for k in ("params", "metrics", "stats"):
        if doc.get(k) is not None and not isinstance(doc.get(k), dict):
            raise _rerr(k, "must be an object")
    return Result(scenario=str(doc.get("scenario", "")), planner=str(doc.get("planner", "")), status=status,
                  trajectories=trajs, seed=doc.get("seed"), params=doc.get("params") or {},
                  message=str(doc.get("message") or ""), runtime_s=float(rt),
                  metrics=doc.get("metrics") or {}, stats=doc.get("stats") or {})


def load_result(path: str | Path) -> Result:
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except OSError as e:
        raise ResultError(f"{p}: cannot read: {e.strerror or e}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ResultError(f"{p}: not valid JSON: {str(e).splitlines()[0]}") from None
    return result_from_dict(doc)


def save_result(res: Result, path: str | Path) -> None:
    from .jsonio import write_json_atomic

    write_json_atomic(path, res.to_dict())
