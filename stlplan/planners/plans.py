"""The values planners hand each other: deadlines, seeds, a robot's plan, a group's plans.

Plain types at the bottom of :mod:`stlplan.planners`: everything else there
imports them, they import nothing of it.
"""

from __future__ import annotations

import math
import numbers
import os
import time
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..result import Status

__all__ = ["Deadline", "Progress", "LowLevelPlan", "GroupPlan", "derive_seed", "check_time_limit", "as_deadline",
           "check_seed"]


# --------------------------------------------------------------------------- time
def check_time_limit(seconds, what: str = "time_limit") -> float:
    """``seconds`` as a float: a positive number of seconds or ``math.inf``; else :class:`ParameterError`."""
    if isinstance(seconds, (bool, np.bool_)) or not isinstance(seconds, numbers.Real) or not seconds > 0:
        raise ParameterError(f"{what}: must be a positive number of seconds (or math.inf), got {seconds!r}")
    return float(seconds)


class Progress:
    """What a running solve tells its ``progress`` callback (:meth:`~stlplan.planners.Planner.solve`).

    One dict, updated in place and passed to the callback at each report
    (copy what you keep): ``phase`` (``"start-up"``, then ``"planning"``),
    ``robots``, ``planned`` (robots with a plan), ``time_limit`` (s),
    ``started`` (``time.perf_counter()`` when planning began) and, from the
    team planners, ``conflicts`` (conflicts left in the constraint-tree node
    being expanded; PP: in its last complete pass), ``ct_nodes``
    (constraint-tree nodes) and ``restarts``. Reports come from the solving
    thread at the planner's own steps (a robot planned, a node expanded),
    not on a clock; the callback must return quickly.
    """

    __slots__ = ("callback", "info")

    def __init__(self, callback, **info):
        self.callback, self.info = callback, info

    def __call__(self, **news) -> None:
        self.info.update(news)
        self.callback(self.info)


def _clock():
    """The clock of every :class:`Deadline`: wall-clock time (``time.perf_counter``), or with the environment
    variable ``STLPLAN_CLOCK=process`` when this module is imported the process's CPU time
    (``time.process_time``): for benchmarks on a machine shared with other work, where a run's wall-clock
    time measures the machine's load as much as the planner (the planners plan in one thread; their time
    limits and ``runtime_s`` then count CPU seconds)."""
    name = os.environ.get("STLPLAN_CLOCK", "wall").strip().lower()
    if name in ("process", "cpu"):
        return "process", time.process_time
    return "wall", time.perf_counter


#: the clock's name (``"wall"`` or ``"process"``) and the function :class:`Deadline` reads
CLOCK, _now = _clock()


class Deadline:
    """A wall-clock limit on planning: ``remaining()``, ``expired()``, ``elapsed()``, ``sub(seconds)``
    (the process's CPU time instead with ``STLPLAN_CLOCK=process``, :data:`CLOCK`).

    ``Deadline(5.0)`` expires 5 s after it is made; ``Deadline.never()``
    does not expire. The planners' entry points take ``time_limit=``
    seconds or one of these (:func:`as_deadline`); inside, they hand each
    other Deadlines: a multi-robot planner gives each low-level call a
    :meth:`sub` deadline, which never outlives its parent. A deadline also
    carries the solve's :class:`Progress` (``report(**news)``; nothing
    without one), which its sub deadlines share.
    """

    __slots__ = ("start", "end", "progress")

    def __init__(self, seconds: float):
        seconds = check_time_limit(seconds, "deadline")
        self.start = _now()
        self.end = self.start + seconds
        self.progress: Progress | None = None

    def report(self, **news) -> None:
        """Tell the solve's progress callback ``news`` (e.g. ``planned=3``); nothing when it has none."""
        if self.progress is not None:
            self.progress(**news)

    @classmethod
    def never(cls) -> "Deadline":
        return cls(math.inf)

    def remaining(self) -> float:
        return self.end - _now()

    def expired(self) -> bool:
        return _now() >= self.end

    def elapsed(self) -> float:
        return _now() - self.start

    def sub(self, seconds: float) -> "Deadline":
        """A deadline ``seconds`` from now (any number: zero or less is already expired), capped by this one."""
        d = object.__new__(Deadline)
        d.start = _now()
        d.end = min(self.end, d.start + float(seconds))
        d.progress = self.progress
        return d

    def postpone(self, seconds: float) -> None:
        """Move the end ``seconds`` later (start-up work done after the deadline was made)."""
        self.end += float(seconds)
        self.start += float(seconds)


def as_deadline(time_limit) -> Deadline:
    """The ``time_limit=`` of the planners' entry points as a :class:`Deadline`: a number of seconds (or
    ``math.inf``) starts a new one, a Deadline is taken as it is; anything else is a
    :class:`ParameterError` naming ``time_limit``."""
    if isinstance(time_limit, Deadline):
        return time_limit
    return Deadline(check_time_limit(time_limit, "time_limit"))


# --------------------------------------------------------------------------- seeds
def check_seed(seed) -> int:
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ParameterError(f"seed: must be a non-negative integer, got {seed!r}")
    return int(seed)


def derive_seed(*parts: int) -> int:
    """The seed of a sub-task: a deterministic 32-bit number from the parent seed and the sub-task's
    integers (``SeedSequence``), the one way every planner derives seeds."""
    return int(np.random.SeedSequence([int(p) & 0xFFFFFFFF for p in parts]).generate_state(1)[0])


# --------------------------------------------------------------------------- plans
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


@dataclass
class GroupPlan:
    """The plans of a group of robots planned together (a K-CBS meta-robot): ``status``, ``plans``
    (robot index -> :class:`LowLevelPlan`, every member when solved), ``message``, ``stats``."""

    status: Status
    plans: dict = field(default_factory=dict)
    message: str = ""
    stats: dict = field(default_factory=dict)

    def __bool__(self) -> bool:
        return self.status == Status.SOLVED
