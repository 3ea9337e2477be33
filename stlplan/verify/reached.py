"""The ``reached`` check: each robot is within ``goal_radius`` of its goal by the horizon and rests
there."""

from __future__ import annotations

import numpy as np

from .checker import Checker
from .swept import _seg_origin_inf, _slab


def check_reached(chk: Checker) -> None:
    """Each robot within ``goal_radius`` of its goal by the horizon (exact between samples), its last sample inside."""
    sc = chk.sc
    gr = float(sc.goal_radius) + chk.tol.goal
    T = float(sc.horizon)
    for r in sc.robots:
        tr = chk.usable.get(r.name)
        if tr is None:
            chk.fail("reached", f"{r.name} has no usable trajectory")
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
            chk.arrival[r.name] = float(th[k] + max(s[k], 0.0) * (th[k + 1] - th[k]))
        else:
            closest = float(_seg_origin_inf(d0, u).min())
            chk.fail("reached", f"{r.name} is never within goal_radius {sc.goal_radius:g} m of its goal by "
                                f"the horizon {T:g} s (closest {closest:.4g} m, inf-norm)")
        last = float(np.max(np.abs(P[-1])))
        if last > gr:
            chk.fail("reached", f"{r.name}'s last sample (t={t[-1]:.2f} s) is {last:.4g} m from its goal "
                                f"(> goal_radius {sc.goal_radius:g} m): it would rest outside the goal region")
