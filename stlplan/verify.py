"""The independent verifier: is a result a *verified success*?

:func:`verify` checks a result's raw trajectories against its scenario, as
``FORMATS.md`` ("Verified success") demands, and reports every part apart:

``status``
    the result says ``solved``.
``trajectories`` (:attr:`Report.well_formed`)
    exactly one trajectory per robot (none missing, unknown or repeated);
    ``t`` starts at 0, increases strictly, steps of at most ``scenario.dt``.
``safe``
    at *all* times, not only at the samples.  Positions are linear between
    samples, so every test is an exact swept-volume test:

    * static obstacles: the footprint inflated by ``epsilon`` (a square of
      half-width ``s + epsilon`` for a box robot, a disc of radius
      ``r + epsilon`` for a disc robot) swept along each segment (the convex
      hull of the squares at both ends; the segment's ``r + epsilon``
      neighbourhood) must not meet any obstacle (touching counts as a hit);
      candidates come from an ``STRtree`` of the obstacles, the test is a
      vectorized shapely predicate;
    * bounds: the inflated footprint stays inside; bounds and footprints
      are convex, so the samples decide exactly;
    * moving obstacles: the robot's and the obstacle's breakpoints are
      merged so that the relative motion is linear on each piece, and the
      relative segment is swept against the obstacle's shape; checked over
      ``[0, max(last sample of any robot, horizon)]`` (robots rest at their
      last sample);
    * other robots: on the merged time grid of all robots (each holds its
      last sample) the relative position of two robots is linear on each
      piece.  Two boxes: a slab (Liang-Barsky) test of the relative segment
      against the square of half-width ``s_i + s_j + 2 epsilon``; two
      discs: the segment's distance to the origin must exceed
      ``r_i + r_j + 2 epsilon``; a box and a disc: the shapely distance of
      the relative segment to the box must exceed ``r + 2 epsilon``.  Pairs
      are pruned per block of pieces by the bounding boxes of both robots.
``reached``
    some time ``<= horizon`` at which ``||p - goal||_inf <= goal_radius``
    (found exactly between samples), and the last sample inside the goal
    region (robots rest at their last sample).
``kinodynamic``
    for a ``unicycle`` robot: the trajectory's ``model`` is ``unicycle``;
    ``v`` in ``[v_min, v_max]``, ``|omega| <= omega_max``, ``|dv/dt| <=
    a_max`` and ``|domega/dt| <= alpha_max`` between samples; the samples
    follow ``x' = v cos(theta)``, ``y' = v sin(theta)``, ``theta' = omega``
    (trapezoid-rule residuals within a bound derived from the limits and the
    step, see :class:`Tolerances`); at rest at the first and at the last
    sample; the start state is the scenario's start, held until the
    robot's ``start_time``.  For a ``single_integrator`` robot: the speed of
    every segment in the robot's norm, the start and the hold.
``spec``
    when the scenario has a ``spec``: its robustness (discrete time, on the
    grid ``k * dt``, :func:`stlplan.mission.spec_robustness`) is >= 0.

The verifier shares no code with the planners: it reads the formats
(:mod:`stlplan.scenario`, :mod:`stlplan.result`), uses the geometry
primitives of :mod:`stlplan.geometry` and shapely, and the STL engine only
for the spec.

Examples
--------
>>> from stlplan.verify import verify
>>> rep = verify(scenario, result)                  # doctest: +SKIP
>>> rep.success, rep.problems[:1]                   # doctest: +SKIP
(False, ['safe: r0 and r1 collide between t=3.50 s and t=4.00 s ...'])
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely

from .errors import StlplanError
from .geometry import box_signed_dist, circle_signed_dist, pair_clearance, segments_signed_dist
from .result import Result, Status, Trajectory
from .model import BoxObstacle, CircleObstacle, Robot, Scenario, SingleIntegrator, Unicycle

__all__ = ["Tolerances", "Report", "verify"]

_CHECKS = ("status", "trajectories", "safe", "reached", "kinodynamic", "spec")
_MAX_PER_CHECK = 12
_BLOCK = 16  # pieces per block in the robot-robot pruning
_CHUNK = 200_000  # rows per vectorized batch


# --------------------------------------------------------------------------- tolerances
@dataclass(frozen=True)
class Tolerances:
    """Numerical slack of the verifier (all documented, all small).

    Attributes
    ----------
    rel : float
        Relative slack on every limit: ``v``, ``omega``, ``dv/dt``,
        ``domega/dt``, single-integrator speed.  ``1e-6``: a limit broken
        by 0.0001 % passes, one broken by 2 % fails.
    time : float
        Seconds: ``t[0] == 0`` and ``t[k+1] - t[k] <= dt`` up to this.
    pose : float
        Start position (m, Euclidean) and heading (rad, modulo 2 pi) match
        the scenario up to this; also the hold at the start until
        ``start_time``.
    goal : float
        Metres added to ``goal_radius``.
    bounds : float
        Metres: the inflated footprint may stick out of the bounds by this
        (rounding); obstacle and robot tests have no slack.
    rest : float
        Added to the at-rest limits ``v <= a_max dt``, ``|omega| <=
        alpha_max dt`` at the first and the last sample.
    residual_factor, residual_abs : float
        The position residual of a step of length ``h`` may be
        ``residual_factor * h**3 / 12 * M + residual_abs`` with ``M =
        v_max omega_max**2 + 2 a_max omega_max + alpha_max v_max``, a bound
        of ``|x'''|`` when the controls are smooth within a step (the
        trapezoid rule's error is ``h**3 / 12 |x'''|``).  The heading
        residual may be ``alpha_max h**2 / 4 + residual_abs``: the largest
        gap between ``int omega`` and its trapezoid for any ``omega`` with
        ``|omega'| <= alpha_max``.
    """

    rel: float = 1e-6
    time: float = 1e-9
    pose: float = 1e-6
    goal: float = 1e-9
    bounds: float = 1e-9
    rest: float = 1e-9
    residual_factor: float = 4.0
    residual_abs: float = 1e-6


# --------------------------------------------------------------------------- report
@dataclass
class Report:
    """What :func:`verify` found.

    Attributes
    ----------
    success : bool
        ``solved and well_formed and safe and reached and kinodynamic`` and
        the spec not failed.
    solved : bool
        The result's status is ``solved``.
    well_formed : bool
        One trajectory per robot, time grids valid.
    safe, reached, kinodynamic : bool
    spec_ok : bool or None
        ``None`` when the scenario has no spec.
    spec_robustness : float or None
    min_clearance : dict
        ``robots`` (footprint clearance between robots, minimum over pairs
        and continuous time), ``obstacles`` (to static obstacles and the
        bounds), ``moving`` (to moving obstacles); ``None`` where there is
        nothing to measure.  A value is exact down to minus the robot's
        size (deeper penetrations are reported no deeper than that between
        samples).
    path_length : dict[str, float]
    arrival_time : dict[str, float or None]
        First time within ``goal_radius`` of the goal (None: never by the
        horizon).
    problems : list of str
        Human-readable violations, each prefixed with its check
        (``"safe: ..."``), the first few per check.
    status : str
        The result's status.
    n_robots : int
    """

    success: bool
    solved: bool
    well_formed: bool
    safe: bool
    reached: bool
    kinodynamic: bool
    spec_ok: bool | None
    spec_robustness: float | None
    min_clearance: dict
    path_length: dict
    arrival_time: dict
    problems: list = field(default_factory=list)
    status: str = "solved"
    n_robots: int = 0
    horizon: float = 0.0
    epsilon: float = 0.0

    def failed_checks(self) -> list[str]:
        """Names of the checks that failed."""
        out = []
        for name, ok in (("status", self.solved), ("trajectories", self.well_formed), ("safe", self.safe),
                         ("reached", self.reached), ("kinodynamic", self.kinodynamic),
                         ("spec", self.spec_ok is not False)):
            if not ok:
                out.append(name)
        return out

    def to_dict(self) -> dict:
        """Plain JSON-ready dict (infinite values as ``None``)."""
        def f(v):
            if v is None:
                return None
            v = float(v)
            return v if math.isfinite(v) else None

        return {
            "success": bool(self.success), "status": self.status, "solved": bool(self.solved),
            "well_formed": bool(self.well_formed), "safe": bool(self.safe), "reached": bool(self.reached),
            "kinodynamic": bool(self.kinodynamic),
            "spec_ok": None if self.spec_ok is None else bool(self.spec_ok),
            "spec_robustness": f(self.spec_robustness),
            "min_clearance": {k: f(v) for k, v in self.min_clearance.items()},
            "path_length": {k: float(v) for k, v in self.path_length.items()},
            "arrival_time": {k: f(v) for k, v in self.arrival_time.items()},
            "failed_checks": self.failed_checks(),
            "problems": list(self.problems),
        }

    def summary_lines(self) -> list[str]:
        """One line per check, then the problems (for ``stlplan verify``)."""
        def yn(ok):
            return "yes" if ok else "NO "

        def m(v):
            return "n/a" if v is None or not math.isfinite(v) else f"{v:.3f} m"

        mc = self.min_clearance
        lines = [f"{'status':<13}{'yes' if self.solved else 'NO '}  ({self.status})",
                 f"{'trajectories':<13}{yn(self.well_formed)}  ({self.n_robots} robots)"]
        extra = f", min moving-obstacle clearance {m(mc.get('moving'))}" if mc.get("moving") is not None else ""
        lines.append(f"{'safe':<13}{yn(self.safe)}  (min robot clearance {m(mc.get('robots'))}, "
                     f"min obstacle clearance {m(mc.get('obstacles'))}{extra}; epsilon {self.epsilon:g} m)")
        arr = [v for v in self.arrival_time.values() if v is not None]
        if self.reached and arr:
            lines.append(f"{'reached':<13}yes  (last arrival {max(arr):.2f} s <= horizon {self.horizon:g} s)")
        else:
            lines.append(f"{'reached':<13}{yn(self.reached)}  ({len(arr)} of {self.n_robots} robots arrive by "
                         f"the horizon {self.horizon:g} s)")
        lines.append(f"{'kinodynamic':<13}{yn(self.kinodynamic)}  ({len(self.path_length)} trajectories checked)")
        if self.spec_ok is None:
            lines.append(f"{'spec':<13}n/a  (no spec)")
        else:
            r = "n/a" if self.spec_robustness is None else f"{self.spec_robustness:.4g}"
            lines.append(f"{'spec':<13}{yn(self.spec_ok)}  (robustness {r})")
        lines.append(f"{'success':<13}{yn(self.success)}")
        for p in self.problems:
            lines.append(f"  - {p}")
        return [ln.rstrip() for ln in lines]


# --------------------------------------------------------------------------- elementwise geometry
def _wrap(a):
    return (np.asarray(a, float) + math.pi) % (2.0 * math.pi) - math.pi


def _slab(d0: np.ndarray, u: np.ndarray, W: np.ndarray):
    """Does the segment ``d0 + s u`` (s in [0, 1]) meet the closed square ``[-W, W]^2``?

    Liang-Barsky clipping, elementwise over rows.  Returns ``(hit, s_in)``
    with ``s_in`` the first parameter inside (meaningful where ``hit``).
    """
    lo = np.zeros(len(d0))
    hi = np.ones(len(d0))
    for ax in (0, 1):
        p, q = d0[:, ax], u[:, ax]
        moving = q != 0
        qs = np.where(moving, q, 1.0)
        a = (-W - p) / qs
        b = (W - p) / qs
        inside = np.abs(p) <= W
        t0 = np.where(moving, np.minimum(a, b), np.where(inside, -np.inf, np.inf))
        t1 = np.where(moving, np.maximum(a, b), np.where(inside, np.inf, -np.inf))
        lo = np.maximum(lo, t0)
        hi = np.minimum(hi, t1)
    return lo <= hi, lo


def _seg_origin_inf(d0: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``min_s ||d0 + s u||_inf`` over s in [0, 1], elementwise (exact)."""
    dx, dy, ux, uy = d0[:, 0], d0[:, 1], u[:, 0], u[:, 1]
    best = np.maximum(np.abs(dx), np.abs(dy))
    end = np.maximum(np.abs(dx + ux), np.abs(dy + uy))
    best = np.minimum(best, end)
    for num, den in ((-dx, ux), (-dy, uy), (dy - dx, ux - uy), (-(dx + dy), ux + uy)):
        ok = den != 0
        s = np.clip(np.where(ok, num / np.where(ok, den, 1.0), 0.0), 0.0, 1.0)
        best = np.minimum(best, np.maximum(np.abs(dx + s * ux), np.abs(dy + s * uy)))
    return best


def _seg_origin_2(d0: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``min_s ||d0 + s u||_2`` over s in [0, 1], elementwise (exact)."""
    uu = np.sum(u * u, axis=1)
    ok = uu > 0
    s = np.clip(np.where(ok, -np.sum(d0 * u, axis=1) / np.where(ok, uu, 1.0), 0.0), 0.0, 1.0)
    r = d0 + s[:, None] * u
    return np.hypot(r[:, 0], r[:, 1])


def _lines(A: np.ndarray, B: np.ndarray):
    return shapely.linestrings(np.stack([A, B], axis=1))


_CORNERS = np.array([[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]])


def _swept_squares(A: np.ndarray, B: np.ndarray, w: np.ndarray):
    """Convex hulls of the squares of half-width ``w`` at ``A`` and ``B``."""
    c = _CORNERS[None, :, :] * np.asarray(w, float).reshape(-1, 1, 1)
    pts = np.concatenate([A[:, None, :] + c, B[:, None, :] + c], axis=1)
    return shapely.convex_hull(shapely.multipoints(pts))


class _Shape:
    """An obstacle shape packed for the exact tests (static, or a moving one at the origin)."""

    def __init__(self, ob):
        self.ob = ob
        if isinstance(ob, CircleObstacle):
            self.kind = "circle"
            self.c = np.asarray(ob.center, float)
            self.R = float(ob.radius)
            self.geom = shapely.Point(self.c)
            self.bbox = np.r_[self.c - self.R, self.c + self.R]
        else:
            self.kind = "box" if isinstance(ob, BoxObstacle) else "polygon"
            if isinstance(ob, BoxObstacle):
                (x0, y0), (x1, y1) = ob.lo, ob.hi
                self.geom = shapely.box(x0, y0, x1, y1)
            else:
                self.geom = shapely.Polygon(ob.vertices())
            self.V = np.asarray(ob.vertices(), float)
            self.Vn = np.roll(self.V, -1, axis=0)
            self.bbox = np.r_[self.V.min(axis=0), self.V.max(axis=0)]
            shapely.prepare(self.geom)

    def describe(self) -> str:
        if self.kind == "circle":
            return f"circle at ({self.c[0]:g}, {self.c[1]:g})"
        c = 0.5 * (self.bbox[:2] + self.bbox[2:])
        return f"{self.kind} at ({c[0]:g}, {c[1]:g})"

    def hits(self, A, B, shape: str, w: np.ndarray) -> np.ndarray:
        """Does the footprint of half-size ``w`` swept along A->B meet the shape (closed)?"""
        w = np.broadcast_to(np.asarray(w, float), (len(A),))
        if shape == "box":
            H = _swept_squares(A, B, w)
            if self.kind == "circle":
                return shapely.distance(H, self.geom) <= self.R
            return shapely.intersects(H, self.geom)
        L = _lines(A, B)
        if self.kind == "circle":
            return shapely.distance(L, self.geom) <= self.R + w
        return shapely.distance(L, self.geom) <= w

    def seg_distance(self, A, B, norm: str) -> np.ndarray:
        """Exact minimum distance in ``norm`` from the segments A->B to the shape (0 inside)."""
        if self.kind == "circle":
            if norm == "2":
                return np.maximum(_seg_origin_2(A - self.c, B - A) - self.R, 0.0)
            return self._circle_inf(A, B)
        inter = shapely.intersects(_lines(A, B), self.geom)
        dA = segments_signed_dist(A, self.V, self.Vn, norm).min(axis=1)
        dB = segments_signed_dist(B, self.V, self.Vn, norm).min(axis=1)
        dV = segments_signed_dist(self.V, A, B, norm).min(axis=0)
        # two segments that do not cross are closest at an endpoint of one of them
        return np.where(inter, 0.0, np.minimum(np.minimum(dA, dB), dV))

    def _circle_inf(self, A, B) -> np.ndarray:
        """inf-norm distance from segments to the disc: a convex function along the segment."""
        C, R = self.c[None, :], np.array([self.R])

        def f(s):
            P = A + s[:, None] * (B - A)
            return np.maximum(circle_signed_dist(P, C, R, "inf")[:, 0], 0.0)

        lo = np.zeros(len(A))
        hi = np.ones(len(A))
        g = 0.5 * (math.sqrt(5.0) - 1.0)
        x1, x2 = hi - g * (hi - lo), lo + g * (hi - lo)
        f1, f2 = f(x1), f(x2)
        for _ in range(64):
            left = f1 <= f2
            hi = np.where(left, x2, hi)
            lo = np.where(left, lo, x1)
            nx1 = hi - g * (hi - lo)
            nx2 = lo + g * (hi - lo)
            x1n = np.where(left, nx1, x2)
            x2n = np.where(left, x1, nx2)
            f1n = np.where(left, f(nx1), f2)
            f2n = np.where(left, f1, f(nx2))
            x1, x2, f1, f2 = x1n, x2n, f1n, f2n
        return np.minimum.reduce([f(np.zeros(len(A))), f(np.ones(len(A))), f1, f2])

    def point_signed(self, P, norm: str) -> np.ndarray:
        """Signed distance of points to the shape in ``norm``."""
        if self.kind == "circle":
            return circle_signed_dist(P, self.c[None], np.array([self.R]), norm)[:, 0]
        if self.kind == "box":
            return box_signed_dist(P, self.bbox[None, :2], self.bbox[None, 2:], norm)[:, 0]
        d = segments_signed_dist(P, self.V, self.Vn, norm).min(axis=1)
        return np.where(shapely.contains_xy(self.geom, P[:, 0], P[:, 1]), -d, d)


def _min_signed(shapes: list, P: np.ndarray, norm: str) -> np.ndarray:
    """Signed distance of points (N, 2) to the nearest of the shapes: (N,)."""
    out = np.full(len(P), np.inf)
    boxes = [s for s in shapes if s.kind == "box"]
    circles = [s for s in shapes if s.kind == "circle"]
    if boxes:
        lo = np.array([s.bbox[:2] for s in boxes])
        hi = np.array([s.bbox[2:] for s in boxes])
        out = np.minimum(out, box_signed_dist(P, lo, hi, norm).min(axis=1))
    if circles:
        C = np.array([s.c for s in circles])
        R = np.array([s.R for s in circles])
        out = np.minimum(out, circle_signed_dist(P, C, R, norm).min(axis=1))
    for s in shapes:
        if s.kind == "polygon":
            out = np.minimum(out, s.point_signed(P, norm))
    return out


def _count(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"


def _norm(shape: str) -> str:
    return "inf" if shape == "box" else "2"


# --------------------------------------------------------------------------- the verifier
class _Verifier:
    def __init__(self, sc: Scenario, res: Result, tol: Tolerances):
        self.sc = sc
        self.res = res
        self.tol = tol
        self.eps = float(sc.epsilon)
        self.msgs: dict[str, list[str]] = {c: [] for c in _CHECKS}
        self.counts: dict[str, int] = {c: 0 for c in _CHECKS}
        self.ok: dict[str, bool] = {c: True for c in _CHECKS}
        self.robots: dict[str, Robot] = {r.name: r for r in sc.robots}
        self.usable: dict[str, Trajectory] = {}
        self.clear = {"robots": math.inf, "obstacles": math.inf, "moving": math.inf}
        self.arrival: dict[str, float | None] = {r.name: None for r in sc.robots}
        self.path_length: dict[str, float] = {}

    def fail(self, check: str, msg: str) -> None:
        self.ok[check] = False
        self.counts[check] += 1
        if len(self.msgs[check]) < _MAX_PER_CHECK:
            self.msgs[check].append(f"{check}: {msg}")

    # ------------------------------------------------------------------ structure
    def check_structure(self) -> None:
        st = self.res.status
        if st != Status.SOLVED:
            extra = f" ({self.res.message})" if self.res.message else ""
            self.fail("status", f"result status is {str(st.value if hasattr(st, 'value') else st)!r}, "
                                f"not 'solved'{extra}")
        seen: set[str] = set()
        dt = float(self.sc.dt)
        for i, tr in enumerate(self.res.trajectories):
            name = tr.robot
            if name not in self.robots:
                self.fail("trajectories", f"trajectories[{i}] is for {name!r}, which is not a robot of the scenario")
                continue
            if name in seen:
                self.fail("trajectories", f"trajectories[{i}]: a second trajectory for {name} "
                                          "(the first one is checked)")
                continue
            seen.add(name)
            why = self._unusable(tr)
            if why:
                self.fail("trajectories", f"{name}: {why}; its trajectory is not checked further")
                continue
            t = tr.t
            if len(t) > 1:
                h = np.diff(t)
                big = np.flatnonzero(h > dt + self.tol.time)
                if len(big):
                    k = int(big[0])
                    self.fail("trajectories", f"{name}: step of {h[k]:.6g} s > dt = {dt:g} s between "
                                              f"t={t[k]:.6g} s and t={t[k + 1]:.6g} s "
                                              f"({_count(len(big), 'such step')})")
            self.usable[name] = tr
            self.path_length[name] = tr.path_length()
        for r in self.sc.robots:
            if r.name not in seen:
                self.fail("trajectories", f"no trajectory for robot {r.name}")

    def _unusable(self, tr: Trajectory) -> str | None:
        n = len(tr.t)
        if n == 0:
            return "no samples"
        for k in ("x", "y", "theta", "v", "omega"):
            a = getattr(tr, k)
            if a is not None and len(a) != n:
                return f"{k} has {len(a)} samples, t has {n}"
        for k in ("t", "x", "y", "theta", "v", "omega"):
            a = getattr(tr, k)
            if a is not None and not np.all(np.isfinite(a)):
                return f"{k} is not finite"
        if abs(float(tr.t[0])) > self.tol.time:
            return f"t starts at {tr.t[0]:.6g} s, not 0"
        if n > 1 and not np.all(np.diff(tr.t) > 0):
            k = int(np.flatnonzero(np.diff(tr.t) <= 0)[0])
            return f"t is not strictly increasing (t[{k}]={tr.t[k]:.6g}, t[{k + 1}]={tr.t[k + 1]:.6g})"
        return None

    # ------------------------------------------------------------------ safety
    def check_static(self) -> None:
        sc, eps = self.sc, self.eps
        b = np.asarray(sc.bounds, float)
        shapes = [_Shape(o) for o in sc.obstacles]
        tree = shapely.STRtree([shapely.box(*s.bbox) for s in shapes]) if shapes else None
        best = upper = math.inf
        segA, segB, segS, owner, seg_k = [], [], [], [], []
        names = list(self.usable)
        for ri, name in enumerate(names):
            tr, rb = self.usable[name], self.robots[name]
            P = tr.xy
            # bounds: convex footprint, convex bounds, linear motion -> the samples decide
            cb = np.minimum(np.minimum(P[:, 0] - b[0], b[2] - P[:, 0]),
                            np.minimum(P[:, 1] - b[1], b[3] - P[:, 1])) - rb.size
            best = min(best, float(cb.min()))
            bad = np.flatnonzero(cb < eps - self.tol.bounds)
            if len(bad):
                k = int(bad[0])
                self.fail("safe", f"{name} leaves the bounds at t={tr.t[k]:.2f} s (footprint clearance "
                                  f"{cb[k]:.4g} m < epsilon = {eps:g}; {_count(len(bad), 'sample')})")
            if not shapes:
                continue
            # an actual clearance value (an upper bound of the minimum): every 16th sample, all obstacles
            sub = P[np.unique(np.r_[np.arange(0, len(P), 16), len(P) - 1])]
            upper = min(upper, float(_min_signed(shapes, sub, _norm(rb.shape)).min()) - rb.size)
            A, B = (P[:-1], P[1:]) if len(P) > 1 else (P, P)
            segA.append(A)
            segB.append(B)
            segS.append(np.full(len(A), rb.size))
            owner.append(np.full(len(A), ri))
            seg_k.append(np.arange(len(A)))
        if shapes and segA:
            A, B = np.concatenate(segA), np.concatenate(segB)
            S = np.concatenate(segS)
            # look at every segment that could come within epsilon (the safety decision) or below
            # an actual clearance value (the exact minimum)
            best = min(best, upper)
            Ex = np.maximum(S + eps, best + S)
            own, ks = np.concatenate(owner), np.concatenate(seg_k)
            isbox = np.array([self.robots[n].shape == "box" for n in names])[own]
            lo, hi = np.minimum(A, B), np.maximum(A, B)
            q = shapely.box(lo[:, 0] - Ex, lo[:, 1] - Ex, hi[:, 0] + Ex, hi[:, 1] + Ex)
            si, oi = tree.query(q)
            order = np.argsort(oi, kind="stable")
            si, oi = si[order], oi[order]
            bounds_at = np.searchsorted(oi, np.arange(len(shapes) + 1))
            for o in range(len(shapes)):
                rows = si[bounds_at[o]:bounds_at[o + 1]]
                if not len(rows):
                    continue
                sh = shapes[o]
                gap = np.max(np.maximum(sh.bbox[None, :2] - hi[rows], lo[rows] - sh.bbox[None, 2:]), axis=1)
                for shape, mask in (("box", isbox[rows]), ("disc", ~isbox[rows])):
                    rr = rows[mask]
                    if not len(rr):
                        continue
                    norm = _norm(shape)
                    c = sh.seg_distance(A[rr], B[rr], norm) - S[rr]
                    ends = np.minimum(sh.point_signed(A[rr], norm), sh.point_signed(B[rr], norm)) - S[rr]
                    best = min(best, float(c.min()), float(ends.min()))
                    near = gap[mask] <= S[rr] + eps
                    dec = rr[near]
                    if not len(dec):
                        continue
                    hit = sh.hits(A[dec], B[dec], shape, S[dec] + eps)
                    self._report_obstacle_hits(dec[hit], c[near][hit], own, ks, names,
                                               f"obstacle {o} ({sh.describe()})")
        if names:
            self.clear["obstacles"] = best

    def _report_obstacle_hits(self, rows, clear, own, ks, names, what: str) -> None:
        if not len(rows):
            return
        for ri in np.unique(own[rows]):
            name = names[ri]
            tr = self.usable[name]
            mine = own[rows] == ri
            kk = np.sort(ks[rows[mine]])
            k = int(kk[0])
            t0 = float(tr.t[k])
            t1 = float(tr.t[min(k + 1, len(tr.t) - 1)])
            self.fail("safe", f"{name} hits {what} between t={t0:.2f} s and t={t1:.2f} s "
                              f"(clearance {float(clear[mine].min()):.4g} m <= epsilon = {self.eps:g}; "
                              f"{_count(len(kk), 'segment')})")

    def check_moving(self) -> None:
        sc, eps = self.sc, self.eps
        if not sc.dynamic_obstacles or not self.usable:
            return
        T_all = max(float(tr.t[-1]) for tr in self.usable.values())
        T_chk = max(T_all, float(sc.horizon))
        best = math.inf
        for oi, dob in enumerate(sc.dynamic_obstacles):
            sh = _Shape(dob.shape)
            wt = np.asarray(dob.times, float)
            for name, tr in self.usable.items():
                rb = self.robots[name]
                tg = np.unique(np.concatenate([tr.t, wt[(wt > 0) & (wt < T_chk)], [0.0, T_chk]]))
                P = np.stack([np.interp(tg, tr.t, tr.x), np.interp(tg, tr.t, tr.y)], axis=1)
                Q = P - dob.position(tg)
                A, B = (Q[:-1], Q[1:]) if len(Q) > 1 else (Q, Q)
                norm = _norm(rb.shape)
                cpt = sh.point_signed(Q, norm) - rb.size
                d = sh.seg_distance(A, B, norm) - rb.size
                best = min(best, float(cpt.min()), float(d.min()))
                near = np.flatnonzero(d <= eps + 1e-9)  # shapely decides; d only narrows the search
                if not len(near):
                    continue
                hit = near[sh.hits(A[near], B[near], rb.shape, np.full(len(near), rb.size + eps))]
                if len(hit):
                    k = int(hit[0])
                    self.fail("safe", f"{name} is hit by moving obstacle {oi} ({sh.kind}) between "
                                      f"t={tg[k]:.2f} s and t={tg[min(k + 1, len(tg) - 1)]:.2f} s "
                                      f"(clearance {float(d[hit].min()):.4g} m <= epsilon = {eps:g}; "
                                      f"{_count(len(hit), 'piece')})")
        self.clear["moving"] = best

    def check_pairs(self) -> None:
        names = list(self.usable)
        R = len(names)
        if R < 2:
            return
        eps = self.eps
        trs = [self.usable[n] for n in names]
        rbs = [self.robots[n] for n in names]
        tg = np.unique(np.concatenate([tr.t for tr in trs]))
        P = np.stack([np.stack([np.interp(tg, tr.t, tr.x), np.interp(tg, tr.t, tr.y)], axis=1) for tr in trs])
        if len(tg) == 1:
            tg = np.array([0.0, 0.0])
            P = np.concatenate([P, P], axis=1)
        N = len(tg)
        E = N - 1
        K = -(-E // _BLOCK)
        starts = np.arange(K) * _BLOCK
        lo = np.minimum.reduceat(P, starts, axis=1)
        hi = np.maximum.reduceat(P, starts, axis=1)
        nxt = P[:, np.minimum(starts + _BLOCK, N - 1)]
        lo, hi = np.minimum(lo, nxt), np.maximum(hi, nxt)
        size = np.array([r.size for r in rbs])
        isbox = np.array([r.shape == "box" for r in rbs])
        # an upper bound of the minimum clearance: the clearance at block starts
        best0 = math.inf
        Ps = P[:, starts]
        for i in range(R - 1):
            for j in range(i + 1, R):
                c = pair_clearance(Ps[i], Ps[j], rbs[i].shape, rbs[i].size, rbs[j].shape, rbs[j].size)
                best0 = min(best0, float(c.min()))
        thr = max(2.0 * eps, best0)
        # candidate (pair, block): lower bound of the clearance <= thr
        cand_i, cand_j, cand_k = [], [], []
        for i in range(R - 1):
            js = np.arange(i + 1, R)
            gap = np.max(np.maximum(lo[js] - hi[i][None], lo[i][None] - hi[js]), axis=2)  # (m, K)
            lb = np.maximum(gap, 0.0) - size[i] - size[js][:, None]
            jj, kk = np.nonzero(lb <= thr)
            cand_i.append(np.full(len(jj), i))
            cand_j.append(js[jj])
            cand_k.append(kk)
        ci, cj, ck = np.concatenate(cand_i), np.concatenate(cand_j), np.concatenate(cand_k)
        best = best0
        hits: dict[tuple[int, int], list] = {}
        per = max(1, _CHUNK // _BLOCK)
        offs = np.arange(_BLOCK)
        for c0 in range(0, len(ci), per):
            I, J, Kb = ci[c0:c0 + per], cj[c0:c0 + per], ck[c0:c0 + per]
            idx = np.minimum(starts[Kb][:, None] + offs[None, :], E - 1)  # (C, L)
            I2 = np.repeat(I, _BLOCK)
            J2 = np.repeat(J, _BLOCK)
            ix = idx.ravel()
            D0 = P[I2, ix] - P[J2, ix]
            D1 = P[I2, ix + 1] - P[J2, ix + 1]
            U = D1 - D0
            si, sj = size[I2], size[J2]
            clear = np.empty(len(ix))
            hit = np.zeros(len(ix), bool)
            bb = isbox[I2] & isbox[J2]
            dd = ~isbox[I2] & ~isbox[J2]
            mx = ~(bb | dd)
            if bb.any():
                Wb = si[bb] + sj[bb] + 2.0 * eps
                h, _ = _slab(D0[bb], U[bb], Wb)
                hit[bb] = h
                clear[bb] = _seg_origin_inf(D0[bb], U[bb]) - si[bb] - sj[bb]
            if dd.any():
                dist = _seg_origin_2(D0[dd], U[dd])
                hit[dd] = dist <= si[dd] + sj[dd] + 2.0 * eps
                clear[dd] = dist - si[dd] - sj[dd]
            if mx.any():
                sbox = np.where(isbox[I2[mx]], si[mx], sj[mx])
                rdisc = np.where(isbox[I2[mx]], sj[mx], si[mx])
                boxes = shapely.box(-sbox, -sbox, sbox, sbox)
                dist = shapely.distance(_lines(D0[mx], D1[mx]), boxes)
                hit[mx] = dist <= rdisc + 2.0 * eps
                clear[mx] = dist - rdisc
            best = min(best, float(clear.min()))
            for r in np.flatnonzero(hit):
                key = (int(I2[r]), int(J2[r]))
                hits.setdefault(key, []).append((int(ix[r]), float(clear[r])))
        for (i, j), lst in sorted(hits.items()):
            ks = sorted(set(k for k, _ in lst))
            k = ks[0]
            cmin = min(c for _, c in lst)
            self.fail("safe", f"{names[i]} and {names[j]} collide between t={tg[k]:.2f} s and t={tg[k + 1]:.2f} s "
                              f"(clearance {cmin:.4g} m <= 2 epsilon = {2 * eps:g}; {_count(len(ks), 'piece')})")
        self.clear["robots"] = best

    # ------------------------------------------------------------------ reached
    def check_reached(self) -> None:
        sc = self.sc
        gr = float(sc.goal_radius) + self.tol.goal
        T = float(sc.horizon)
        for r in sc.robots:
            tr = self.usable.get(r.name)
            if tr is None:
                self.fail("reached", f"{r.name} has no usable trajectory")
                continue
            g = r.goal_xy
            t = tr.t
            P = tr.xy - g[None]
            # the trajectory up to the horizon (the robot holds its last sample)
            tt = t[t <= T]
            Ph = np.stack([np.interp(np.r_[tt, T], t, P[:, 0]), np.interp(np.r_[tt, T], t, P[:, 1])], axis=1)
            th = np.r_[tt, T]
            d0, u = Ph[:-1], Ph[1:] - Ph[:-1]
            hit, s = _slab(d0, u, np.full(len(d0), gr))
            if hit.any():
                k = int(np.flatnonzero(hit)[0])
                self.arrival[r.name] = float(th[k] + max(s[k], 0.0) * (th[k + 1] - th[k]))
            else:
                closest = float(_seg_origin_inf(d0, u).min())
                self.fail("reached", f"{r.name} is never within goal_radius {sc.goal_radius:g} m of its goal by "
                                     f"the horizon {T:g} s (closest {closest:.4g} m, inf-norm)")
            last = float(np.max(np.abs(P[-1])))
            if last > gr:
                self.fail("reached", f"{r.name}'s last sample (t={t[-1]:.2f} s) is {last:.4g} m from its goal "
                                     f"(> goal_radius {sc.goal_radius:g} m): it would rest outside the goal region")

    # ------------------------------------------------------------------ kinodynamic
    def check_kinodynamic(self) -> None:
        for name, tr in self.usable.items():
            rb = self.robots[name]
            self._check_start(rb, tr)
            if isinstance(rb.dynamics, Unicycle):
                self._check_unicycle(rb, tr)
            else:
                self._check_single_integrator(rb, tr)

    def _first(self, name: str, what: str, bad: np.ndarray, times: np.ndarray, vals: np.ndarray, fmt) -> None:
        idx = np.flatnonzero(bad)
        if len(idx):
            k = int(idx[0])
            where = f"at t={times[k]:.2f} s" if what == "sample" else f"on the step from t={times[k]:.2f} s"
            self.fail("kinodynamic", f"{name}: {fmt(vals[k])} {where} ({_count(len(idx), what)})")

    def _check_start(self, rb: Robot, tr: Trajectory) -> None:
        tol = self.tol.pose
        st = rb.start_xy
        d = float(np.hypot(tr.x[0] - st[0], tr.y[0] - st[1]))
        if d > tol:
            self.fail("kinodynamic", f"{rb.name} starts at ({tr.x[0]:.4g}, {tr.y[0]:.4g}), {d:.3g} m from its "
                                     f"scenario start ({st[0]:g}, {st[1]:g})")
        if isinstance(rb.dynamics, Unicycle) and tr.theta is not None:
            dth = abs(float(_wrap(tr.theta[0] - rb.start[2])))
            if dth > tol:
                self.fail("kinodynamic", f"{rb.name} starts with heading {tr.theta[0]:.4g} rad, not the "
                                         f"scenario's {rb.start[2]:g} rad (off by {dth:.3g} rad)")
        if rb.start_time > 0:
            ts = np.r_[tr.t[tr.t <= rb.start_time], rb.start_time]
            dev = np.hypot(np.interp(ts, tr.t, tr.x) - st[0], np.interp(ts, tr.t, tr.y) - st[1])
            bad = np.flatnonzero(dev > tol)
            if len(bad):
                k = int(bad[0])
                self.fail("kinodynamic", f"{rb.name} moves before its start_time {rb.start_time:g} s "
                                         f"({dev[k]:.3g} m from its start at t={ts[k]:.2f} s)")

    def _check_single_integrator(self, rb: Robot, tr: Trajectory) -> None:
        dyn: SingleIntegrator = rb.dynamics
        if len(tr.t) < 2:
            return
        h = np.diff(tr.t)
        dx, dy = np.diff(tr.x), np.diff(tr.y)
        dist = np.maximum(np.abs(dx), np.abs(dy)) if dyn.norm == "inf" else np.hypot(dx, dy)
        sp = dist / h
        lim = dyn.v_max * (1.0 + self.tol.rel)
        self._first(rb.name, "step", sp > lim, tr.t, sp,
                    lambda v: f"speed {v:.6g} m/s ({dyn.norm}-norm) > v_max = {dyn.v_max:g} m/s")

    def _check_unicycle(self, rb: Robot, tr: Trajectory) -> None:
        u: Unicycle = rb.dynamics
        tol = self.tol
        name = rb.name
        if tr.model != "unicycle":
            self.fail("kinodynamic", f"{name} is a unicycle robot but its trajectory is a {tr.model} one: "
                                     "kinodynamically infeasible (no heading, speed and turn rate that obey the "
                                     "unicycle limits)")
            return
        missing = [k for k in ("theta", "v", "omega") if getattr(tr, k) is None]
        if missing:
            self.fail("kinodynamic", f"{name}: a unicycle trajectory needs {', '.join(missing)}")
            return
        t, x, y, th, v, om = tr.t, tr.x, tr.y, tr.theta, tr.v, tr.omega
        rel = 1.0 + tol.rel
        vlo = u.v_min - tol.rel * max(abs(u.v_min), u.v_max)
        self._first(name, "sample", v > u.v_max * rel, t, v,
                    lambda a: f"speed v = {a:.6g} m/s > v_max = {u.v_max:g} m/s")
        self._first(name, "sample", v < vlo, t, v, lambda a: f"speed v = {a:.6g} m/s < v_min = {u.v_min:g} m/s")
        self._first(name, "sample", np.abs(om) > u.omega_max * rel, t, om,
                    lambda a: f"turn rate |omega| = {abs(a):.6g} rad/s > omega_max = {u.omega_max:g} rad/s")
        dt = float(self.sc.dt)
        for k, label in ((0, "first"), (len(t) - 1, "last")):
            if v[k] > u.a_max * dt * rel + tol.rest or abs(om[k]) > u.alpha_max * dt * rel + tol.rest:
                why = "starts moving" if k == 0 else "is still moving when its trajectory ends"
                self.fail("kinodynamic", f"{name} is not at rest at its {label} sample (t={t[k]:.2f} s): "
                                         f"v = {v[k]:.4g} m/s, omega = {om[k]:.4g} rad/s (rest means v <= a_max dt "
                                         f"= {u.a_max * dt:.4g}, |omega| <= alpha_max dt = {u.alpha_max * dt:.4g}); "
                                         f"it {why}")
        if len(t) < 2:
            return
        h = np.diff(t)
        acc = np.diff(v) / h
        alp = np.diff(om) / h
        self._first(name, "step", np.abs(acc) > u.a_max * rel, t, acc,
                    lambda a: f"acceleration |dv/dt| = {abs(a):.6g} m/s^2 > a_max = {u.a_max:g} m/s^2")
        self._first(name, "step", np.abs(alp) > u.alpha_max * rel, t, alp,
                    lambda a: f"angular acceleration |domega/dt| = {abs(a):.6g} rad/s^2 > alpha_max = "
                              f"{u.alpha_max:g} rad/s^2")
        c, s = np.cos(th), np.sin(th)
        rx = np.diff(x) - 0.5 * h * (v[:-1] * c[:-1] + v[1:] * c[1:])
        ry = np.diff(y) - 0.5 * h * (v[:-1] * s[:-1] + v[1:] * s[1:])
        rth = _wrap(np.diff(th) - 0.5 * h * (om[:-1] + om[1:]))
        M = u.v_max * u.omega_max ** 2 + 2.0 * u.a_max * u.omega_max + u.alpha_max * u.v_max
        tol_p = tol.residual_factor * h ** 3 / 12.0 * M + tol.residual_abs
        tol_th = u.alpha_max * h ** 2 / 4.0 + tol.residual_abs
        rp = np.maximum(np.abs(rx), np.abs(ry))
        self._first(name, "step", rp > tol_p, t, np.stack([rp, tol_p], axis=1),
                    lambda a: f"position does not follow v and theta (x' = v cos theta, y' = v sin theta): "
                              f"residual {a[0]:.4g} m > {a[1]:.3g} m")
        self._first(name, "step", np.abs(rth) > tol_th, t, np.stack([np.abs(rth), tol_th], axis=1),
                    lambda a: f"heading does not follow omega (theta' = omega): residual {a[0]:.4g} rad > "
                              f"{a[1]:.3g} rad")

    # ------------------------------------------------------------------ spec
    def check_spec(self) -> tuple[bool | None, float | None]:
        if not self.sc.spec:
            return None, None
        from .mission import spec_robustness

        try:
            rho = spec_robustness(self.sc, list(self.usable.values()))
        except StlplanError as e:
            self.fail("spec", f"cannot evaluate the spec: {e}")
            return False, None
        if not rho >= 0:
            self.fail("spec", f"spec {self.sc.spec!r} is violated (robustness {rho:.4g} < 0)")
            return False, rho
        return True, rho

    # ------------------------------------------------------------------ run
    def run(self) -> Report:
        self.check_structure()
        if self.usable:
            self.check_static()
            self.check_moving()
            self.check_pairs()
            self.check_kinodynamic()
        else:
            self.fail("safe", "no usable trajectory to check")
            self.fail("kinodynamic", "no usable trajectory to check")
        self.check_reached()
        spec_ok, rho = self.check_spec()
        problems: list[str] = []
        for c in _CHECKS:
            problems += self.msgs[c]
            more = self.counts[c] - len(self.msgs[c])
            if more > 0:
                problems.append(f"{c}: ... and {more} more")
        ok = self.ok
        success = (ok["status"] and ok["trajectories"] and ok["safe"] and ok["reached"] and ok["kinodynamic"]
                   and spec_ok is not False)
        mc = {k: (None if not math.isfinite(v) else v) for k, v in self.clear.items()}
        if not self.sc.dynamic_obstacles:
            mc.pop("moving")
        st = self.res.status
        return Report(success=success, solved=ok["status"], well_formed=ok["trajectories"], safe=ok["safe"],
                      reached=ok["reached"], kinodynamic=ok["kinodynamic"], spec_ok=spec_ok,
                      spec_robustness=rho, min_clearance=mc, path_length=dict(self.path_length),
                      arrival_time=dict(self.arrival), problems=problems,
                      status=str(st.value if hasattr(st, "value") else st), n_robots=len(self.sc.robots),
                      horizon=float(self.sc.horizon), epsilon=self.eps)


def verify(scenario: Scenario, result: Result, *, tol: Tolerances | None = None) -> Report:
    """Check a result independently of the planner that made it.

    Parameters
    ----------
    scenario : Scenario
    result : Result
    tol : Tolerances, optional
        Numerical slack; the defaults are documented on :class:`Tolerances`.

    Returns
    -------
    Report
        ``report.success`` is the verdict; ``report.problems`` says why not.
    """
    return _Verifier(scenario, result, tol or Tolerances()).run()
