"""The ``kinodynamic`` check: the start and its hold, the unicycle limits and equations of motion, the
single integrator's speed."""

from __future__ import annotations

import math

import numpy as np

from ..model import Robot, SingleIntegrator, Unicycle
from ..result import Trajectory
from .checker import Checker, _count


def _wrap(a):
    return (np.asarray(a, float) + math.pi) % (2.0 * math.pi) - math.pi


def check_kinodynamic(chk: Checker) -> None:
    """The start and its hold, then the unicycle's limits and motion or the single integrator's speed."""
    for name, tr in chk.usable.items():
        rb = chk.robots[name]
        _check_start(chk, rb, tr)
        if isinstance(rb.dynamics, Unicycle):
            _check_unicycle(chk, rb, tr)
        else:
            _check_single_integrator(chk, rb, tr)


def _first(chk: Checker, name: str, what: str, bad: np.ndarray, times: np.ndarray, vals: np.ndarray, fmt) -> None:
    idx = np.flatnonzero(bad)
    if len(idx):
        k = int(idx[0])
        where = f"at t={times[k]:.2f} s" if what == "sample" else f"on the step from t={times[k]:.2f} s"
        chk.fail("kinodynamic", f"{name}: {fmt(vals[k])} {where} ({_count(len(idx), what)})")


def _check_start(chk: Checker, rb: Robot, tr: Trajectory) -> None:
    tol = chk.tol.pose
    st = rb.start_xy
    d = float(np.hypot(tr.x[0] - st[0], tr.y[0] - st[1]))
    if d > tol:
        chk.fail("kinodynamic", f"{rb.name} starts at ({tr.x[0]:.4g}, {tr.y[0]:.4g}), {d:.3g} m from its "
                                f"scenario start ({st[0]:g}, {st[1]:g})")
    if isinstance(rb.dynamics, Unicycle) and tr.theta is not None:
        dth = abs(float(_wrap(tr.theta[0] - rb.start[2])))
        if dth > tol:
            chk.fail("kinodynamic", f"{rb.name} starts with heading {tr.theta[0]:.4g} rad, not the "
                                    f"scenario's {rb.start[2]:g} rad (off by {dth:.3g} rad)")
    if rb.start_time > 0:
        ts = np.r_[tr.t[tr.t <= rb.start_time], rb.start_time]
        dev = np.hypot(np.interp(ts, tr.t, tr.x) - st[0], np.interp(ts, tr.t, tr.y) - st[1])
        bad = np.flatnonzero(dev > tol)
        if len(bad):
            k = int(bad[0])
            chk.fail("kinodynamic", f"{rb.name} moves before its start_time {rb.start_time:g} s "
                                    f"({dev[k]:.3g} m from its start at t={ts[k]:.2f} s)")


def _check_single_integrator(chk: Checker, rb: Robot, tr: Trajectory) -> None:
    dyn: SingleIntegrator = rb.dynamics
    if len(tr.t) < 2:
        return
    h = np.diff(tr.t)
    dx, dy = np.diff(tr.x), np.diff(tr.y)
    dist = np.maximum(np.abs(dx), np.abs(dy)) if dyn.norm == "inf" else np.hypot(dx, dy)
    sp = dist / h
    lim = dyn.v_max * (1.0 + chk.tol.rel)
    _first(chk, rb.name, "step", sp > lim, tr.t, sp,
           lambda v: f"speed {v:.6g} m/s ({dyn.norm}-norm) > v_max = {dyn.v_max:g} m/s")


def _check_unicycle(chk: Checker, rb: Robot, tr: Trajectory) -> None:
    u: Unicycle = rb.dynamics
    tol = chk.tol
    name = rb.name
    if tr.model != "unicycle":
        chk.fail("kinodynamic", f"{name} is a unicycle robot but its trajectory is a {tr.model} one: "
                                "kinodynamically infeasible (no heading, speed and turn rate that obey the "
                                "unicycle limits)")
        return
    missing = [k for k in ("theta", "v", "omega") if getattr(tr, k) is None]
    if missing:
        chk.fail("kinodynamic", f"{name}: a unicycle trajectory needs {', '.join(missing)}")
        return
    t, x, y, th, v, om = tr.t, tr.x, tr.y, tr.theta, tr.v, tr.omega
    rel = 1.0 + tol.rel
    vlo = u.v_min - tol.rel * max(abs(u.v_min), u.v_max)
    _first(chk, name, "sample", v > u.v_max * rel, t, v,
           lambda a: f"speed v = {a:.6g} m/s > v_max = {u.v_max:g} m/s")
    _first(chk, name, "sample", v < vlo, t, v, lambda a: f"speed v = {a:.6g} m/s < v_min = {u.v_min:g} m/s")
    _first(chk, name, "sample", np.abs(om) > u.omega_max * rel, t, om,
           lambda a: f"turn rate |omega| = {abs(a):.6g} rad/s > omega_max = {u.omega_max:g} rad/s")
    dt = float(chk.sc.dt)
    for k, label in ((0, "first"), (len(t) - 1, "last")):
        if abs(v[k]) > u.a_max * dt * rel + tol.rest or abs(om[k]) > u.alpha_max * dt * rel + tol.rest:
            why = "starts moving" if k == 0 else "is still moving when its trajectory ends"
            chk.fail("kinodynamic", f"{name} is not at rest at its {label} sample (t={t[k]:.2f} s): "
                                    f"v = {v[k]:.4g} m/s, omega = {om[k]:.4g} rad/s (rest means |v| <= a_max dt "
                                    f"= {u.a_max * dt:.4g}, |omega| <= alpha_max dt = {u.alpha_max * dt:.4g}); "
                                    f"it {why}")
    if len(t) < 2:
        return
    h = np.diff(t)
    acc = np.diff(v) / h
    alp = np.diff(om) / h
    _first(chk, name, "step", np.abs(acc) > u.a_max * rel, t, acc,
           lambda a: f"acceleration |dv/dt| = {abs(a):.6g} m/s^2 > a_max = {u.a_max:g} m/s^2")
    _first(chk, name, "step", np.abs(alp) > u.alpha_max * rel, t, alp,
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
    _first(chk, name, "step", rp > tol_p, t, np.stack([rp, tol_p], axis=1),
           lambda a: f"position does not follow v and theta (x' = v cos theta, y' = v sin theta): "
                          f"residual {a[0]:.4g} m > {a[1]:.3g} m")
    _first(chk, name, "step", np.abs(rth) > tol_th, t, np.stack([np.abs(rth), tol_th], axis=1),
           lambda a: f"heading does not follow omega (theta' = omega): residual {a[0]:.4g} rad > "
                          f"{a[1]:.3g} rad")
