"""Built-in STL signals, resolved from a plan's trajectories.

A :class:`TraceContext` resamples every robot of a plan on one uniform grid
``t_k = k * dt`` (``dt`` = the scenario's time step unless given) from 0 to
the last sample of any robot, and turns :class:`~stlplan.stl.formula.Signal`
references into arrays of shape ``(n,)`` for
:func:`stlplan.stl.robustness.robustness`:

>>> from stlplan.stl import parse, robustness_at_zero
>>> ctx = TraceContext(scenario, result.trajectories)          # doctest: +SKIP
>>> f = parse("G[0,30](dist_inf(r0, r1) > 0.5)")               # doctest: +SKIP
>>> robustness_at_zero(f, ctx.resolve, ctx.n, ctx.dt)          # doctest: +SKIP

Positions between samples are linear interpolations (the result format's
convention); before its first sample a robot is at its first sample (a
trajectory starts at t = 0, so this never happens) and after its last sample
it holds it.  Distances follow :mod:`stlplan.geometry`: a ``box`` robot's
footprint clearance is measured in the inf-norm, a ``disc`` robot's in the
Euclidean norm.

Built-in signals (robot arguments are robot names, the others numbers):

========================================  ===================================================
``x(r)``, ``y(r)``                        position (m)
``theta(r)``                              heading (rad), interpolated along the shortest turn
                                          and wrapped to [-pi, pi)
``speed(r)``                              ``v`` of a unicycle trajectory (interpolated);
                                          otherwise the Euclidean speed of the segment
                                          the sample lies on (0 after the last sample)
``dist_inf(r1, r2)``                      ``||p1 - p2||_inf``
``dist2(r1, r2)``                         ``||p1 - p2||_2``
``clear(r1, r2)``                         footprint clearance,
                                          :func:`stlplan.geometry.pair_clearance`
``dist_goal(r)``                          ``||p - goal||_inf``
``reach(r, radius)``                      ``radius - dist_goal(r)`` (>= 0 iff inside)
``dist_obs(r)``                           footprint clearance to the nearest static obstacle
                                          and to the bounds (:class:`~stlplan.geometry.World`)
``dist_obs(r, k)``                        footprint clearance to static obstacle ``k`` (index
                                          in ``scenario.obstacles``)
``dist_dyn(r)``                           footprint clearance to the nearest moving obstacle
                                          (only in scenarios that have moving obstacles)
``in_box(r, xmin, ymin, xmax, ymax)``     signed inf-norm depth of the position in the box:
                                          ``min(x - xmin, xmax - x, y - ymin, ymax - y)``,
                                          >= 0 iff inside, minus the inf-norm distance outside
``dist_point(r, px, py)``                 ``||p - (px, py)||_inf``
========================================  ===================================================

A robot argument is a robot's name, written bare when it is an identifier
(``x(r0)``) and quoted otherwise (``x("amr-01")``, docs/STL.md).

:func:`check_signal` holds the rules every built-in signal's arguments obey
(name, arity, argument types, robots of the scenario, an obstacle index in
range, ``xmin <= xmax``, moving obstacles for ``dist_dyn``, two different
robots for the pairwise signals); :func:`check_spec` applies them to every
signal of a spec text and names the column of the first bad one.  The
scenario loader (every ``spec`` is checked when it loads) and
:class:`TraceContext` (every signal it resolves) both use them.  A
violation raises :class:`~stlplan.errors.SpecError` naming the signal.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import replace
from typing import Callable, Sequence

import numpy as np

from stlplan.errors import SpecError
from stlplan.geometry import World, pair_clearance
from stlplan.result import Trajectory
from stlplan.scenario import BoxObstacle, CircleObstacle, Scenario
from stlplan.stl.formula import Formula, Signal, _fmt_num
from stlplan.stl.parser import parse_with_positions

__all__ = ["TraceContext", "BUILTIN_SIGNALS", "BUILTIN_SIGNATURES", "check_signal", "check_spec"]

_R, _F = "r", "f"

#: Built-in signals: every accepted argument list as ``((argument name, kind), ...)``,
#: kind ``'r'`` a robot name, ``'f'`` a number.
BUILTIN_SIGNATURES: dict[str, tuple[tuple[tuple[str, str], ...], ...]] = {
    "x": ((("robot", _R),),),
    "y": ((("robot", _R),),),
    "theta": ((("robot", _R),),),
    "speed": ((("robot", _R),),),
    "dist_inf": ((("robot", _R), ("robot", _R)),),
    "dist2": ((("robot", _R), ("robot", _R)),),
    "clear": ((("robot", _R), ("robot", _R)),),
    "dist_goal": ((("robot", _R),),),
    "reach": ((("robot", _R), ("radius", _F)),),
    "dist_obs": ((("robot", _R),), (("robot", _R), ("obstacle index", _F))),
    "dist_dyn": ((("robot", _R),),),
    "in_box": ((("robot", _R), ("xmin", _F), ("ymin", _F), ("xmax", _F), ("ymax", _F)),),
    "dist_point": ((("robot", _R), ("px", _F), ("py", _F)),),
}

#: Built-in signal names and their argument kinds ('r' robot name, 'f' number); a
#: signal with several accepted argument lists (``dist_obs``) has a tuple of them.
BUILTIN_SIGNALS: dict[str, tuple[str, ...] | tuple[tuple[str, ...], ...]] = {
    name: (tuple(k for _, k in forms[0]) if len(forms) == 1 else tuple(tuple(k for _, k in f) for f in forms))
    for name, forms in BUILTIN_SIGNATURES.items()
}

_PAIRWISE = frozenset({"dist_inf", "dist2", "clear"})
_MAX_LISTED = 8


def _robot_list(names: list[str]) -> str:
    shown = ", ".join(repr(n) for n in names[:_MAX_LISTED])
    return shown + (f", ... ({len(names)} robots)" if len(names) > _MAX_LISTED else "")


def check_signal(sig: Signal, scenario: Scenario) -> tuple:
    """Check a built-in signal against the scenario; return its arguments.

    The rules (one place for the scenario loader and :class:`TraceContext`):
    the name is a built-in (:data:`BUILTIN_SIGNATURES`), the number of
    arguments is one it takes, a robot argument is the name of a robot of
    ``scenario`` and a number argument a number; ``dist_obs(r, k)`` takes an
    integer ``k`` indexing ``scenario.obstacles``, ``in_box`` needs
    ``xmin <= xmax`` and ``ymin <= ymax``, ``dist_dyn`` a scenario with moving
    obstacles, and the pairwise signals two different robots.

    Returns
    -------
    tuple
        The arguments: robot names (``str``) and numbers (``float``).

    Raises
    ------
    SpecError
        Naming the signal, e.g. ``reach(r0) takes 2 arguments (robot, radius), got 1``
        or ``inbox(r1, 4, 2.5, 6, 5.5): unknown signal 'inbox' (did you mean 'in_box'? built-ins: ...)``.
    """
    forms = BUILTIN_SIGNATURES.get(sig.name)
    if forms is None:
        close = difflib.get_close_matches(sig.name, BUILTIN_SIGNATURES, n=1)
        hint = f"did you mean {close[0]!r}? " if close else ""
        raise SpecError(f"{sig}: unknown signal {sig.name!r} ({hint}built-ins: {', '.join(sorted(BUILTIN_SIGNATURES))})")
    form = next((f for f in forms if len(f) == len(sig.args)), None)
    if form is None:
        counts = " or ".join(str(len(f)) for f in forms)
        noun = "argument" if counts == "1" else "arguments"
        lists = " or ".join("(" + ", ".join(n for n, _ in f) + ")" for f in forms)
        raise SpecError(f"{sig} takes {counts} {noun} {lists}, got {len(sig.args)}")
    robots = [r.name for r in scenario.robots]
    known = set(robots)
    out = []
    for j, ((what, kind), a) in enumerate(zip(form, sig.args), start=1):
        if kind == _R:
            if not isinstance(a, str):
                raise SpecError(f"{sig}: argument {j} ({what}) must be a robot name, got the number {_fmt_num(a)}")
            if a not in known:
                raise SpecError(f"{sig}: unknown robot {a!r} (robots: {_robot_list(robots)})")
            out.append(a)
        else:
            if isinstance(a, str):
                raise SpecError(f"{sig}: argument {j} ({what}) must be a number, got the name {a!r}")
            out.append(float(a))
    if sig.name in _PAIRWISE and out[0] == out[1]:
        raise SpecError(f"{sig}: the two robots must be different")
    if sig.name == "dist_obs" and len(out) == 2:
        k, n = out[1], len(scenario.obstacles)
        if n == 0:
            raise SpecError(f"{sig}: the scenario has no static obstacles (argument 2 is an obstacle index)")
        if not (k.is_integer() and 0 <= k < n):
            raise SpecError(f"{sig}: argument 2 (obstacle index) must be an integer in 0..{n - 1}, got {_fmt_num(k)}")
    if sig.name == "dist_dyn" and not scenario.dynamic_obstacles:
        raise SpecError(f"{sig}: the scenario has no moving obstacles")
    if sig.name == "in_box" and not (out[1] <= out[3] and out[2] <= out[4]):
        raise SpecError(f"{sig}: needs xmin <= xmax and ymin <= ymax")
    return tuple(out)


def check_spec(text: str, scenario: Scenario) -> Formula:
    """Parse a spec and check every signal in it with :func:`check_signal`.

    Returns
    -------
    Formula
        ``parse(text)``.

    Raises
    ------
    SpecError
        A syntax error, or the first bad signal in the text, e.g.
        ``spec: column 10: inbox(r1, 4, 2.5, 6, 5.5): unknown signal 'inbox' (...)``.
    """
    formula, sites = parse_with_positions(text)
    seen: set[Signal] = set()
    for site in sites:
        if site.signal in seen:
            continue
        seen.add(site.signal)
        try:
            check_signal(site.signal, scenario)
        except SpecError as e:
            raise SpecError(f"spec: {site.where}: {e}") from None
    return formula

_GRID_TOL = 1e-9


def _wrap(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(a, float) + math.pi) % (2.0 * math.pi) - math.pi


class TraceContext:
    """All robots of a plan resampled on one uniform time grid.

    Parameters
    ----------
    scenario : Scenario
        Gives robot footprints, goals, obstacles and the default ``dt``.
    trajectories : list of Trajectory
        One per robot (a robot without a trajectory can not be resolved;
        a second trajectory for the same robot is an error).
    dt : float, optional
        Grid step in seconds; ``scenario.dt`` by default.
    t_end : float, optional
        Extend the grid to at least this time (robots hold their last
        sample); by default the grid ends at the first grid time at or
        after the last sample of any robot.

    Attributes
    ----------
    dt : float
    n : int
        Number of grid samples.
    times : ndarray, shape (n,)
        ``k * dt``.
    positions : dict[str, ndarray (n, 2)]
        Resampled position of every robot with a trajectory.
    """

    def __init__(self, scenario: Scenario, trajectories: Sequence[Trajectory], dt: float | None = None,
                 *, t_end: float | None = None):
        self.scenario = scenario
        self.dt = float(scenario.dt if dt is None else dt)
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise SpecError(f"dt: must be a positive number of seconds, got {self.dt!r}")
        self._robots = {r.name: r for r in scenario.robots}
        self._traj: dict[str, Trajectory] = {}
        for tr in trajectories:
            if tr.robot in self._traj:
                raise SpecError(f"trajectories: two trajectories for robot {tr.robot!r}")
            if len(tr.t) == 0:
                raise SpecError(f"trajectories: robot {tr.robot!r} has no samples")
            self._traj[tr.robot] = tr
        end = max((float(tr.t[-1]) for tr in self._traj.values()), default=0.0)
        if t_end is not None and math.isfinite(t_end):
            end = max(end, float(t_end))
        steps = end / self.dt
        k = math.floor(steps + _GRID_TOL * max(1.0, steps))
        if k * self.dt < end - _GRID_TOL * max(1.0, end):
            k += 1
        self.n = int(k) + 1
        self.times = np.arange(self.n) * self.dt
        self.positions: dict[str, np.ndarray] = {}
        for name, tr in self._traj.items():
            self.positions[name] = np.stack([np.interp(self.times, tr.t, tr.x),
                                             np.interp(self.times, tr.t, tr.y)], axis=1)
        self._world: World | None = None
        self._cache: dict[Signal, np.ndarray] = {}

    # ------------------------------------------------------------------ helpers
    @property
    def world(self) -> World:
        if self._world is None:
            self._world = World(self.scenario)
        return self._world

    def single_obstacle_world(self, k: int) -> World:
        """A :class:`World` holding static obstacle ``k`` alone (cached)."""
        cache = self.__dict__.setdefault("_worlds1", {})
        w = cache.get(k)
        if w is None:
            sub = replace(self.scenario, obstacles=(self.scenario.obstacles[k],), dynamic_obstacles=())
            w = cache[k] = World(sub)
        return w

    def robot_names(self) -> list[str]:
        """Names of the robots that have a trajectory, in scenario order."""
        return [r.name for r in self.scenario.robots if r.name in self._traj]

    def position(self, robot: str) -> np.ndarray:
        """Resampled positions of ``robot``: (n, 2)."""
        return self.positions[robot]

    def _check_args(self, sig: Signal) -> tuple:
        try:
            args = check_signal(sig, self.scenario)
        except SpecError as e:
            raise SpecError(f"signal {e}") from None
        for kind, a in zip(next(f for f in BUILTIN_SIGNATURES[sig.name] if len(f) == len(args)), args):
            if kind[1] == _R and a not in self._traj:
                raise SpecError(f"signal {sig}: robot {a!r} has no trajectory")
        return args

    # ------------------------------------------------------------------ resolve
    def resolve(self, sig: Signal) -> np.ndarray:
        """The samples of ``sig`` on the grid: ndarray (n,) (read-only, cached)."""
        if not isinstance(sig, Signal):
            raise SpecError(f"resolve: expected a Signal, got {type(sig).__name__}")
        out = self._cache.get(sig)
        if out is None:
            args = self._check_args(sig)
            out = np.asarray(getattr(self, f"_sig_{sig.name}")(sig, *args), dtype=float)
            out.flags.writeable = False
            self._cache[sig] = out
        return out

    __call__ = resolve

    def resolver(self) -> Callable[[Signal], np.ndarray]:
        """``self.resolve`` (for APIs that want a plain callable)."""
        return self.resolve

    # one method per built-in ------------------------------------------------
    def _sig_x(self, sig, r):
        return self.positions[r][:, 0]

    def _sig_y(self, sig, r):
        return self.positions[r][:, 1]

    def _sig_theta(self, sig, r):
        tr = self._traj[r]
        if tr.theta is None:
            raise SpecError(f"signal {sig}: trajectory of {r!r} has no heading")
        th = np.unwrap(tr.theta)
        return _wrap(np.interp(self.times, tr.t, th))

    def _sig_speed(self, sig, r):
        tr = self._traj[r]
        if tr.model == "unicycle" and tr.v is not None:
            return np.interp(self.times, tr.t, tr.v)
        if len(tr.t) < 2:
            return np.zeros(self.n)
        seg = np.hypot(np.diff(tr.x), np.diff(tr.y)) / np.diff(tr.t)
        k = np.searchsorted(tr.t, self.times, side="right") - 1
        inside = (k >= 0) & (k < len(seg))
        return np.where(inside, seg[np.clip(k, 0, len(seg) - 1)], 0.0)

    def _sig_dist_inf(self, sig, r1, r2):
        d = self.positions[r1] - self.positions[r2]
        return np.max(np.abs(d), axis=1)

    def _sig_dist2(self, sig, r1, r2):
        d = self.positions[r1] - self.positions[r2]
        return np.hypot(d[:, 0], d[:, 1])

    def _sig_clear(self, sig, r1, r2):
        a, b = self._robots[r1], self._robots[r2]
        return pair_clearance(self.positions[r1], self.positions[r2], a.shape, a.size, b.shape, b.size)

    def _sig_dist_goal(self, sig, r):
        return np.max(np.abs(self.positions[r] - self._robots[r].goal_xy[None, :]), axis=1)

    def _sig_reach(self, sig, r, radius):
        return radius - self._sig_dist_goal(sig, r)

    def _sig_dist_obs(self, sig, r, k=None):
        rb = self._robots[r]
        P = self.positions[r]
        w = self.world
        if k is None:
            return np.minimum(w.bounds_clearance(P, rb.shape, rb.size), w.static_clearance(P, rb.shape, rb.size))
        obs = self.scenario.obstacles
        k = int(k)  # an integer index of an obstacle (check_signal)
        # World packs boxes, then circles, then polygons: find obstacle k's column
        kinds = [0 if isinstance(o, BoxObstacle) else 1 if isinstance(o, CircleObstacle) else 2 for o in obs]
        order = sorted(range(len(obs)), key=lambda i: (kinds[i], i))
        col = order.index(k)
        return w.obstacle_distances(P, rb.shape)[:, col] - rb.size

    def _sig_dist_dyn(self, sig, r):
        rb = self._robots[r]
        return self.world.dynamic_clearance(self.positions[r], self.times, rb.shape, rb.size)

    def _sig_in_box(self, sig, r, xmin, ymin, xmax, ymax):
        P = self.positions[r]
        return np.minimum(np.minimum(P[:, 0] - xmin, xmax - P[:, 0]), np.minimum(P[:, 1] - ymin, ymax - P[:, 1]))

    def _sig_dist_point(self, sig, r, px, py):
        P = self.positions[r]
        return np.maximum(np.abs(P[:, 0] - px), np.abs(P[:, 1] - py))
