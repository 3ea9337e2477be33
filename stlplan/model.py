"""The plain data types of a planning problem: dynamics, obstacles, robots, the scenario.

Frozen dataclasses with no behaviour beyond small derived values; the
format that reads and writes them (``stlplan.scenario/1``) is
:mod:`stlplan.scenario`, which re-exports every name here. This module sits
at the bottom of the package: it imports numpy and nothing of stlplan but
its errors (:mod:`stlplan.errors`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Iterable

import numpy as np

from .errors import ParameterError

__all__ = ["Unicycle", "SingleIntegrator", "Dynamics", "BoxObstacle", "CircleObstacle", "PolygonObstacle",
           "Obstacle", "DynamicObstacle", "Robot", "Scenario"]


# --------------------------------------------------------------------------- dynamics
@dataclass(frozen=True)
class Unicycle:
    """Unicycle limits (paper defaults): state (x, y, theta, v, omega).

    ``v`` in [v_min, v_max] with ``v_min <= 0`` (negative: the robot may reverse; it
    starts and ends at rest), ``|omega| <= omega_max``, ``|dv/dt| <= a_max``,
    ``|domega/dt| <= alpha_max``.
    """

    v_min: float = 0.0
    v_max: float = 1.0
    a_max: float = 0.5
    omega_max: float = 0.6981
    alpha_max: float = 2.0472
    model: str = field(default="unicycle", init=False)

    def to_dict(self) -> dict:
        return {"model": "unicycle", "v_min": self.v_min, "v_max": self.v_max, "a_max": self.a_max,
                "omega_max": self.omega_max, "alpha_max": self.alpha_max}


@dataclass(frozen=True)
class SingleIntegrator:
    """Single integrator p' = u with ``||u|| <= v_max`` in the 2-norm or the inf-norm."""

    v_max: float = 1.0
    norm: str = "2"
    model: str = field(default="single_integrator", init=False)

    def to_dict(self) -> dict:
        return {"model": "single_integrator", "v_max": self.v_max, "norm": self.norm}


Dynamics = Unicycle | SingleIntegrator


# --------------------------------------------------------------------------- world
@dataclass(frozen=True)
class BoxObstacle:
    """Axis-aligned box; ``size`` is the full (width, height)."""

    center: tuple[float, float]
    size: tuple[float, float]
    type: str = field(default="box", init=False)

    @property
    def lo(self) -> np.ndarray:
        return np.asarray(self.center) - 0.5 * np.asarray(self.size)

    @property
    def hi(self) -> np.ndarray:
        return np.asarray(self.center) + 0.5 * np.asarray(self.size)

    def vertices(self) -> np.ndarray:
        (x0, y0), (x1, y1) = self.lo, self.hi
        return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float)

    def to_dict(self) -> dict:
        return {"type": "box", "center": list(self.center), "size": list(self.size)}


@dataclass(frozen=True)
class CircleObstacle:
    center: tuple[float, float]
    radius: float
    type: str = field(default="circle", init=False)

    def to_dict(self) -> dict:
        return {"type": "circle", "center": list(self.center), "radius": self.radius}


@dataclass(frozen=True)
class PolygonObstacle:
    """Simple polygon (convex or not), vertices in order."""

    vertices_: tuple[tuple[float, float], ...]
    type: str = field(default="polygon", init=False)

    def vertices(self) -> np.ndarray:
        return np.asarray(self.vertices_, dtype=float)

    def to_dict(self) -> dict:
        return {"type": "polygon", "vertices": [list(v) for v in self.vertices_]}


Obstacle = BoxObstacle | CircleObstacle | PolygonObstacle


@dataclass(frozen=True)
class DynamicObstacle:
    """A shape moving piecewise-linearly through timed waypoints.

    ``shape`` is a :class:`CircleObstacle`, :class:`BoxObstacle` or
    :class:`PolygonObstacle` expressed relative to the reference point (its
    center is (0, 0) for circles and boxes; polygon vertices are offsets).
    Before the first waypoint it rests there, after the last likewise.
    """

    shape: Obstacle
    times: tuple[float, ...]
    points: tuple[tuple[float, float], ...]

    def position(self, t) -> np.ndarray:
        """Reference point at times ``t`` (scalar or (n,)) -> (2,) or (n, 2)."""
        t = np.asarray(t, dtype=float)
        pts = np.asarray(self.points, dtype=float)
        ts = np.asarray(self.times, dtype=float)
        x = np.interp(t, ts, pts[:, 0])
        y = np.interp(t, ts, pts[:, 1])
        return np.stack([x, y], axis=-1)

    def at(self, t: float) -> Obstacle:
        """The static obstacle occupied at time ``t``."""
        c = self.position(t)
        s = self.shape
        if isinstance(s, CircleObstacle):
            return CircleObstacle((float(c[0]), float(c[1])), s.radius)
        if isinstance(s, BoxObstacle):
            return BoxObstacle((float(c[0]), float(c[1])), s.size)
        return PolygonObstacle(tuple((float(v[0] + c[0]), float(v[1] + c[1])) for v in s.vertices()))

    def to_dict(self) -> dict:
        d = {k: v for k, v in self.shape.to_dict().items() if k != "center"}
        d["waypoints"] = [[t, list(p)] for t, p in zip(self.times, self.points)]
        return d


# --------------------------------------------------------------------------- robots
@dataclass(frozen=True)
class Robot:
    """One robot: footprint ``shape`` ('box' half-width or 'disc' radius ``size``)."""

    name: str
    start: tuple[float, float, float]
    goal: tuple[float, float]
    shape: str = "box"
    size: float = 0.2
    start_time: float = 0.0
    dynamics: Dynamics = field(default_factory=Unicycle)

    @property
    def start_xy(self) -> np.ndarray:
        return np.asarray(self.start[:2], dtype=float)

    @property
    def goal_xy(self) -> np.ndarray:
        return np.asarray(self.goal, dtype=float)

    @property
    def v_max(self) -> float:
        return self.dynamics.v_max

    def to_dict(self) -> dict:
        return {"name": self.name, "start": list(self.start), "goal": list(self.goal),
                "shape": self.shape, "size": self.size, "start_time": self.start_time,
                "dynamics": self.dynamics.to_dict()}


@dataclass(frozen=True)
class Scenario:
    """A whole planning problem in ``stlplan.scenario/1``."""

    name: str
    bounds: tuple[float, float, float, float]
    robots: tuple[Robot, ...]
    obstacles: tuple[Obstacle, ...] = ()
    dynamic_obstacles: tuple[DynamicObstacle, ...] = ()
    dt: float = 0.1
    horizon: float = 60.0
    goal_radius: float = 0.3
    epsilon: float = 0.0
    spec: str | None = None
    meta: dict = field(default_factory=dict, compare=False, hash=False)

    def robot(self, name: str) -> Robot:
        for r in self.robots:
            if r.name == name:
                return r
        raise ParameterError(f"name: scenario {self.name!r} has no robot {name!r}")

    def robot_index(self, name: str) -> int:
        for i, r in enumerate(self.robots):
            if r.name == name:
                return i
        raise ParameterError(f"name: scenario {self.name!r} has no robot {name!r}")

    def with_robots(self, robots: Iterable[Robot]) -> "Scenario":
        """A copy with another list of robots (e.g. one robot alone)."""
        return replace(self, robots=tuple(robots))

    def with_epsilon(self, epsilon: float) -> "Scenario":
        """A copy with another robustness margin ``epsilon`` (m, >= 0): the one place where
        ``stlplan solve --epsilon`` (and a result's recorded ``metrics["epsilon"]``) overrides the
        scenario's, so that every planner, the verifier and ``simulate`` see the same margin.

        Raises
        ------
        ParameterError
            ``epsilon`` is not a finite number >= 0.
        """
        if isinstance(epsilon, bool) or not isinstance(epsilon, (int, float, np.integer, np.floating)) \
                or not np.isfinite(epsilon) or epsilon < 0:
            raise ParameterError(f"epsilon: must be a number of metres >= 0, got {epsilon!r}")
        return replace(self, epsilon=float(epsilon))

    def as_single_integrators(self, norm: str = "2") -> "Scenario":
        """A copy whose robots are single integrators with their own ``v_max`` (``norm`` ``"2"`` or
        ``"inf"``): the model the ST-GCS and MILP baselines plan, used to compare them with the
        unicycle planners on the same worlds ("geometric" success)."""
        return self.with_robots(replace(r, dynamics=SingleIntegrator(r.v_max, norm)) for r in self.robots)

    @property
    def n_robots(self) -> int:
        return len(self.robots)
