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

An unknown signal name, a wrong number or type of arguments, or an unknown
robot raise :class:`~stlplan.errors.SpecError` naming the signal.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Callable, Sequence

import numpy as np

from stlplan.errors import SpecError
from stlplan.geometry import World, pair_clearance
from stlplan.result import Trajectory
from stlplan.scenario import BoxObstacle, CircleObstacle, Scenario
from stlplan.stl.formula import Signal

__all__ = ["TraceContext", "BUILTIN_SIGNALS"]

#: Built-in signal names and their argument kinds ('r' robot name, 'f' number).
BUILTIN_SIGNALS: dict[str, tuple[str, ...] | tuple[tuple[str, ...], ...]] = {
    "x": ("r",),
    "y": ("r",),
    "theta": ("r",),
    "speed": ("r",),
    "dist_inf": ("r", "r"),
    "dist2": ("r", "r"),
    "clear": ("r", "r"),
    "dist_goal": ("r",),
    "reach": ("r", "f"),
    "dist_obs": (("r",), ("r", "f")),
    "dist_dyn": ("r",),
    "in_box": ("r", "f", "f", "f", "f"),
    "dist_point": ("r", "f", "f"),
}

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

    def _robot(self, sig: Signal, arg) -> str:
        if not isinstance(arg, str):
            raise SpecError(f"signal {sig}: expected a robot name, got the number {arg!r}")
        if arg not in self._robots:
            raise SpecError(f"signal {sig}: unknown robot {arg!r}")
        if arg not in self._traj:
            raise SpecError(f"signal {sig}: robot {arg!r} has no trajectory")
        return arg

    def _check_args(self, sig: Signal) -> tuple:
        kinds = BUILTIN_SIGNALS.get(sig.name)
        if kinds is None:
            raise SpecError(f"signal {sig}: unknown signal {sig.name!r} "
                            f"(built-ins: {', '.join(sorted(BUILTIN_SIGNALS))})")
        options = kinds if isinstance(kinds[0], tuple) else (kinds,)
        match = next((o for o in options if len(o) == len(sig.args)), None)
        if match is None:
            want = " or ".join(str(len(o)) for o in options)
            raise SpecError(f"signal {sig}: {sig.name} takes {want} argument(s), got {len(sig.args)}")
        out = []
        for kind, a in zip(match, sig.args):
            if kind == "r":
                out.append(self._robot(sig, a))
            else:
                if isinstance(a, str):
                    raise SpecError(f"signal {sig}: expected a number, got {a!r}")
                out.append(float(a))
        return tuple(out)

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
        if not float(k).is_integer() or not 0 <= k < len(obs):
            raise SpecError(f"signal {sig}: obstacle index must be an integer in 0..{len(obs) - 1}, got {k:g}")
        k = int(k)
        # World packs boxes, then circles, then polygons: find obstacle k's column
        kinds = [0 if isinstance(o, BoxObstacle) else 1 if isinstance(o, CircleObstacle) else 2 for o in obs]
        order = sorted(range(len(obs)), key=lambda i: (kinds[i], i))
        col = order.index(k)
        return w.obstacle_distances(P, rb.shape)[:, col] - rb.size

    def _sig_dist_dyn(self, sig, r):
        if not self.scenario.dynamic_obstacles:
            raise SpecError(f"signal {sig}: the scenario has no moving obstacles")
        rb = self._robots[r]
        return self.world.dynamic_clearance(self.positions[r], self.times, rb.shape, rb.size)

    def _sig_in_box(self, sig, r, xmin, ymin, xmax, ymax):
        if not (xmin <= xmax and ymin <= ymax):
            raise SpecError(f"signal {sig}: needs xmin <= xmax and ymin <= ymax")
        P = self.positions[r]
        return np.minimum(np.minimum(P[:, 0] - xmin, xmax - P[:, 0]), np.minimum(P[:, 1] - ymin, ymax - P[:, 1]))

    def _sig_dist_point(self, sig, r, px, py):
        P = self.positions[r]
        return np.maximum(np.abs(P[:, 0] - px), np.abs(P[:, 1] - py))
