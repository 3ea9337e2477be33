"""What the verifier reports (:class:`Report`) and the numerical slack it allows (:class:`Tolerances`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

__all__ = ["Tolerances", "Report"]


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
            "epsilon": float(self.epsilon),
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
