"""Time-indexed constraints handed from a multi-robot planner to a low-level one.

A :class:`MovingFootprint` says "stay clear of this footprint moving along this
piecewise-linear path during [t_s, t_e]", i.e. the STL formula

    G[t_s, t_e] ( clearance(p(t), q(t)) > margin )

where ``clearance`` is the footprint clearance of :func:`stlplan.geometry.
pair_clearance` (``||p - q||_inf - s_i - s_j`` for two boxes). Another robot's
whole plan (it rests at its last sample afterwards) is one constraint with
``t_e = inf``; a K-CBS conflict over an interval is one with finite bounds.

:class:`ConstraintSet` holds many and answers vectorized clearance queries for
batches of timed positions, which is what the planners' rollouts need.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import kernels
from .geometry import pair_clearance
from .stl.formula import Always, Predicate, Signal

__all__ = ["MovingFootprint", "ReachBy", "ConstraintSet"]


@dataclass(frozen=True, eq=False)
class MovingFootprint:
    """Avoid ``owner``'s footprint moving along (t, xy) during [t_s, t_e].

    Parameters
    ----------
    owner : name of the robot (or obstacle) whose footprint it is.
    t : (m,) increasing sample times; xy : (m, 2) positions (held after t[-1]).
    shape, size : its footprint.
    t_s, t_e : the interval in seconds (``t_e`` may be ``inf``).
    margin : extra clearance demanded (``2 epsilon`` between robots).
    """

    owner: str
    t: np.ndarray
    xy: np.ndarray
    shape: str
    size: float
    t_s: float = 0.0
    t_e: float = math.inf
    margin: float = 0.0

    def position(self, t) -> np.ndarray:
        t = np.asarray(t, float)
        return np.stack([np.interp(t, self.t, self.xy[:, 0]), np.interp(t, self.t, self.xy[:, 1])], axis=-1)

    def clearance(self, P: np.ndarray, t: np.ndarray, shape: str, size: float) -> np.ndarray:
        """Clearance minus margin of positions P (N,2) at times t (N,); +inf outside [t_s, t_e]."""
        c = pair_clearance(P, self.position(t), shape, size, self.shape, self.size) - self.margin
        active = (t >= self.t_s - 1e-9) & (t <= self.t_e + 1e-9)
        return np.where(active, c, np.inf)

    def to_stl(self, robot: str = "ego"):
        """The constraint as an STL formula over signal ``clear(robot, owner)``."""
        pred = Predicate(((Signal("clear", (robot, self.owner)), 1.0),), -self.margin)
        return Always(self.t_s, self.t_e, pred)


@dataclass(frozen=True)
class ReachBy:
    """Be inside the box ``center +- radius`` (inf-norm) at some time in [t_s, t_e]."""

    center: tuple[float, float]
    radius: float
    t_s: float
    t_e: float


@dataclass
class ConstraintSet:
    """A collection of :class:`MovingFootprint` constraints with fast queries."""

    items: list[MovingFootprint] = field(default_factory=list)
    reach: list[ReachBy] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.items)

    def __bool__(self) -> bool:
        return bool(self.items) or bool(self.reach)

    def clearance(self, P: np.ndarray, t: np.ndarray, shape: str, size: float) -> np.ndarray:
        """Min clearance over all constraints of positions P (N,2) at times t (N,) -> (N,)."""
        P = np.asarray(P, float).reshape(-1, 2)
        t = np.broadcast_to(np.asarray(t, float).reshape(-1), (len(P),))
        out = np.full(len(P), np.inf)
        for c in self.items:
            out = np.minimum(out, c.clearance(P, t, shape, size))
        return out

    def _stack(self, dt: float, kmax: int):
        """Every constraint sampled at the times k * dt, k = 0..kmax, grouped by footprint.

        Returns a list of (shape, size, margins (K,), Q (K, kmax+1, 2), active (K, kmax+1)), contiguous.
        Cached: a constraint set is built once per low-level call and queried thousands of times.
        """
        cache = self.__dict__.setdefault("_stack_cache", {})
        hit = cache.get(dt)
        if hit is not None and hit[0] >= kmax:
            return hit[1]
        kmax = max(kmax, int(hit[0] * 2) if hit else kmax)
        tg = dt * np.arange(kmax + 1)
        groups: dict = {}
        for c in self.items:
            groups.setdefault((c.shape, c.size), []).append(c)
        out = []
        for (shp, sz), cs in groups.items():
            Q = np.stack([c.position(tg) for c in cs])
            act = np.stack([(tg >= c.t_s - 1e-9) & (tg <= c.t_e + 1e-9) for c in cs])
            out.append((shp, sz, np.array([c.margin for c in cs], dtype=float), np.ascontiguousarray(Q, dtype=float),
                        np.ascontiguousarray(act)))
        cache[dt] = (kmax, out)
        return out

    def clearance_grid(self, P: np.ndarray, t: np.ndarray, shape: str, size: float,
                       dt: float | None = None) -> np.ndarray:
        """Clearance of a batch of rollouts sharing one time grid.

        P (B, S, 2) positions, t (S,) increasing times -> (B, S). With ``dt``
        and times on the grid ``k * dt`` (what the planners' rollouts use) all
        constraints are evaluated in one broadcast over a cached resampling;
        otherwise constraint by constraint, only on its active time slice.
        """
        P = np.asarray(P, float)
        t = np.asarray(t, float)
        if dt is not None and self.items and len(t):
            k = np.rint(t / dt)
            if np.all(np.abs(k * dt - t) < 1e-7) and k[0] >= 0:
                k = k.astype(np.int64)
                out = np.full(P.shape[:2], np.inf)
                Pc = np.ascontiguousarray(P)
                for shp, sz, margin, Q, act in self._stack(dt, int(k[-1])):
                    # compiled (the numpy form: min over c of pair_clearance(P, Q[c, k]) - margin[c] where
                    # act[c, k], which the tests compare it with)
                    code = kernels.pair_code(shape, shp)
                    s_i, s_j = (sz, size) if code == kernels.BOX_DISC and shape != "box" else (size, sz)
                    kernels.grid_clearance(Pc, k, Q, act, margin, code, float(s_i), float(s_j), out)
                return out
        out = np.full(P.shape[:2], np.inf)
        for c in self.items:
            lo = int(np.searchsorted(t, c.t_s - 1e-9))
            hi = int(np.searchsorted(t, c.t_e + 1e-9, side="right"))
            if hi <= lo:
                continue
            q = c.position(t[lo:hi])
            cl = pair_clearance(P[:, lo:hi], q[None], shape, size, c.shape, c.size) - c.margin
            out[:, lo:hi] = np.minimum(out[:, lo:hi], cl)
        return out
