"""The ``status`` and ``trajectories`` checks: the result is solved, one well-formed trajectory per
robot."""

from __future__ import annotations

import numpy as np

from ..result import Status, Trajectory
from .checker import Checker, _count


def check_structure(chk: Checker) -> None:
    """The ``status`` (solved) and the ``trajectories`` (one per robot, valid time grids); fills ``chk.usable``."""
    st = chk.res.status
    if st != Status.SOLVED:
        extra = f" ({chk.res.message})" if chk.res.message else ""
        chk.fail("status", f"result status is {str(st.value if hasattr(st, 'value') else st)!r}, "
                           f"not 'solved'{extra}")
    seen: set[str] = set()
    dt = float(chk.sc.dt)
    for i, tr in enumerate(chk.res.trajectories):
        name = tr.robot
        if name not in chk.robots:
            chk.fail("trajectories", f"trajectories[{i}] is for {name!r}, which is not a robot of the scenario")
            continue
        if name in seen:
            chk.fail("trajectories", f"trajectories[{i}]: a second trajectory for {name} "
                                     "(the first one is checked)")
            continue
        seen.add(name)
        why = _unusable(chk, tr)
        if why:
            chk.fail("trajectories", f"{name}: {why}; its trajectory is not checked further")
            continue
        t = tr.t
        if len(t) > 1:
            h = np.diff(t)
            big = np.flatnonzero(h > dt + chk.tol.time)
            if len(big):
                k = int(big[0])
                chk.fail("trajectories", f"{name}: step of {h[k]:.6g} s > dt = {dt:g} s between "
                                         f"t={t[k]:.6g} s and t={t[k + 1]:.6g} s "
                                         f"({_count(len(big), 'such step')})")
        chk.usable[name] = tr
        chk.path_length[name] = tr.path_length()
    for r in chk.sc.robots:
        if r.name not in seen:
            chk.fail("trajectories", f"no trajectory for robot {r.name}")


def _unusable(chk: Checker, tr: Trajectory) -> str | None:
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
    if abs(float(tr.t[0])) > chk.tol.time:
        return f"t starts at {tr.t[0]:.6g} s, not 0"
    if n > 1 and not np.all(np.diff(tr.t) > 0):
        k = int(np.flatnonzero(np.diff(tr.t) <= 0)[0])
        return f"t is not strictly increasing (t[{k}]={tr.t[k]:.6g}, t[{k + 1}]={tr.t[k + 1]:.6g})"
    return None
