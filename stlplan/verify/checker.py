"""The state of one verification (:class:`Checker`): what the checks found so far, and the report made
from it."""

from __future__ import annotations

import math

from ..model import Robot, Scenario
from ..result import Result, Trajectory
from .report import Report, Tolerances

_CHECKS = ("status", "trajectories", "safe", "reached", "kinodynamic", "spec")
_MAX_PER_CHECK = 12


class Checker:
    """One verification in progress: the scenario, the result and the tolerances, and what the checks
    found so far (failures per check, the usable trajectories, clearances, arrival times, path
    lengths). Each check is a function of it (``check_structure(chk)``, ...), run in order by
    :func:`stlplan.verify.verify`; :meth:`report` makes the :class:`Report`."""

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

    def report(self, spec_ok: bool | None, rho: float | None) -> Report:
        """The :class:`Report` of the checks run so far, with the spec's verdict and robustness."""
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


def _count(n: int, word: str) -> str:
    return f"{n} {word}" if n == 1 else f"{n} {word}s"
