"""Closed-loop execution of a plan under bounded disturbances, vectorized over runs x robots.

Every robot of every run is one *agent*; the state arrays hold all agents (``N = runs x robots``)
and one Python loop goes over the fine time steps (``h = dt / substeps``), each step a fixed number
of numpy operations on ``(N,)`` arrays.

Per fine step ``k`` (time ``t_k = k h``), for the true state ``s_k``:

1. **evaluate**: the tracking error (distance from the plan at ``t_k``, in the footprint's norm:
   inf-norm for boxes, 2-norm for discs), the pairwise footprint clearance
   (:func:`stlplan.geometry.pair_clearance`), the clearance to moving obstacles
   (:meth:`stlplan.geometry.World.dynamic_clearance`); the static obstacles and bounds
   (:meth:`~stlplan.geometry.World.clearance`) per chunk of steps, exactly where it matters (see
   :func:`_static_min`);
2. **control**: the controller sees the position plus the estimate error and follows its plan
   delayed by the start-time jitter; unicycles run the tracking law of Kanayama, Kimura, Miyazaki
   and Noguchi (1990)::

       e_x =  cos(th) (x_r - x^) + sin(th) (y_r - y^)        (along-track error, robot frame)
       e_y = -sin(th) (x_r - x^) + cos(th) (y_r - y^)        (cross-track error)
       e_th = wrap(th_r - th)
       v_c = v_r cos(e_th) + kx e_x
       w_c = w_r + v_r (ky e_y + ktheta sin(e_th))

   (``v_r``, ``w_r``: the plan's speed and turn rate, the feed-forward); then the speed noise is
   added and the bounds applied in this order: ``v`` clipped to ``[v_min, v_max]``, the change of
   ``v`` to ``a_max h``, ``w`` (plus its noise) to ``omega_max``, its change to ``alpha_max h``; the
   state advances by :func:`stlplan.dynamics.rk4_step` with those constant accelerations. Single
   integrators: ``u = u_r + kp (p_r - p^) + noise``, clipped to the ``v_max`` ball of the robot's
   norm, ``p += u h`` (exact for a constant velocity).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..dynamics import rk4_step
from ..errors import ParameterError
from ..geometry import World, pair_clearance
from ..model import Scenario, SingleIntegrator, Unicycle
from ..result import Result, Status
from .options import Disturbance, SimOptions

__all__ = ["Execution", "execute"]

_CHUNK_DT = 5  # scenario steps per chunk of the static-obstacle evaluation


@dataclass
class Execution:
    """The raw outcome of ``runs`` executions of one plan (B runs, R robots, n samples on the dt grid).

    Attributes
    ----------
    t : (n,) s, the dt grid ``k dt`` the positions are decimated to.
    positions : (B, R, n, 2) m, executed positions at ``t``.
    tracking_error : (B, R, n) m, distance from the plan at ``t`` (footprint norm).
    max_tracking_error : (B, R) m, its maximum over every fine step.
    pair_min : (B,) m, minimum pairwise footprint clearance over every fine step (inf: one robot).
    obstacle_min : (B,) m, minimum clearance to bounds, static and moving obstacles (inf: none).
    reached : (B, R) bool, inside the goal region at some grid time <= horizon and at the end.
    jitter : (B, R) s, each agent's start-time offset (positive: late).
    bound_use : dict of (B, R) arrays, the largest fraction of each bound used
        (``v / v_max``, ``v / v_min`` when ``v_min < 0``, ``|omega| / omega_max``,
        ``|dv/dt| / a_max``, ``|domega/dt| / alpha_max``; NaN for single integrators but ``speed``).
    states : (B, R, steps + 1, 5) or None, every fine-step state (``SimOptions.record_states``);
        single integrators ``(x, y, 0, |u|, 0)``.
    h : float, s, the fine step.
    """

    t: np.ndarray
    positions: np.ndarray
    tracking_error: np.ndarray
    max_tracking_error: np.ndarray
    pair_min: np.ndarray
    obstacle_min: np.ndarray
    reached: np.ndarray
    jitter: np.ndarray
    bound_use: dict = field(default_factory=dict)
    states: np.ndarray | None = None
    h: float = 0.0


def _references(sc: Scenario, res: Result, n_ref: int, h: float):
    """Each robot's plan on the fine grid ``i h`` (i < n_ref), held after its last sample: arrays
    (R, n_ref) of x, y, theta (unwrapped), v, omega (unicycles; 0 for single integrators) and the
    single integrators' feed-forward velocity (vx, vy) (forward differences, 0 after the end)."""
    if res.status != Status.SOLVED:
        raise ParameterError(f"result: status is {res.status.value!r}, not 'solved': there is no plan to execute")
    by_name = {tr.robot: tr for tr in res.trajectories}
    tf = np.arange(n_ref) * h
    R = len(sc.robots)
    ref = np.zeros((7, R, n_ref))
    for i, rb in enumerate(sc.robots):
        tr = by_name.get(rb.name)
        if tr is None:
            raise ParameterError(f"result: no trajectory for robot {rb.name!r}")
        ref[0, i] = np.interp(tf, tr.t, tr.x)
        ref[1, i] = np.interp(tf, tr.t, tr.y)
        if isinstance(rb.dynamics, Unicycle):
            if tr.theta is None or tr.v is None or tr.omega is None:
                raise ParameterError(
                    f"result: robot {rb.name!r} is a unicycle but its trajectory is {tr.model!r} without "
                    f"theta, v and omega (smooth it first: stlplan smooth)")
            ref[2, i] = np.interp(tf, tr.t, np.unwrap(tr.theta))
            ref[3, i] = np.interp(tf, tr.t, tr.v)
            ref[4, i] = np.interp(tf, tr.t, tr.omega)
        else:
            ref[5, i, :-1] = np.diff(ref[0, i]) / h
            ref[6, i, :-1] = np.diff(ref[1, i]) / h
    return ref


def _draws(seed: int, K: int, B: int, R: int):
    """Unit disturbance draws, prefix-stable in the knot count K (shape (K, B, R), C order) and each
    from its own stream, so that a longer simulation or another bound keeps the same draws."""
    g = [np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(5)]
    jit = g[0].uniform(-1.0, 1.0, (B, R))
    nv = g[1].uniform(-1.0, 1.0, (K, B, R))
    nw = g[2].uniform(-1.0, 1.0, (K, B, R))
    rad = np.sqrt(g[3].uniform(0.0, 1.0, (K, B, R)))
    ang = g[4].uniform(0.0, 2.0 * math.pi, (K, B, R))
    return jit, nv, nw, rad * np.cos(ang), rad * np.sin(ang)


def _knot_values(knots: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Piecewise-linear interpolation of knots (K, B, R) at fractional knot indices s (C,) -> (C, B*R)."""
    j = np.minimum(np.floor(s).astype(np.int64), knots.shape[0] - 2)
    f = np.clip(s - j, 0.0, 1.0)[:, None]
    flat = knots.reshape(knots.shape[0], -1)
    return flat[j] * (1.0 - f) + flat[j + 1] * f


def _static_min(world: World, buf: np.ndarray, groups, sizes: np.ndarray, run_of: np.ndarray,
                run_min: np.ndarray) -> None:
    """Lower ``run_min`` (B,) to the exact minimum static clearance (bounds included) of the chunk of
    positions ``buf`` (C, N, 2), evaluating every sample only where it can matter.

    The clearance at the chunk's first sample is an actual value; a footprint's clearance is
    1-Lipschitz in its position (inf-norm and 2-norm distance alike, both bounded by the 2-norm
    displacement), so an agent whose first-sample clearance minus its largest displacement in the
    chunk stays above its run's minimum so far cannot lower it and is skipped.
    """
    N = buf.shape[1]
    c0 = np.empty(N)
    for shape, idx in groups:
        c0[idx] = world.clearance(buf[0, idx], shape, 0.0) - sizes[idx]
    np.minimum.at(run_min, run_of, c0)
    if buf.shape[0] < 2:
        return
    d = buf - buf[0][None]
    disp = np.sqrt(np.max(d[..., 0] ** 2 + d[..., 1] ** 2, axis=0))
    near = (c0 - disp) < run_min[run_of]
    for shape, idx in groups:
        sel = idx[near[idx]]
        if not len(sel):
            continue
        P = buf[:, sel].reshape(-1, 2)
        c = world.clearance(P, shape, 0.0).reshape(buf.shape[0], len(sel)).min(axis=0) - sizes[sel]
        np.minimum.at(run_min, run_of[sel], c)


def execute(scenario: Scenario, result: Result, disturbance: Disturbance, options: SimOptions) -> Execution:
    """Run ``options.runs`` closed-loop executions of ``result``'s plan under ``disturbance``.

    Parameters
    ----------
    scenario : Scenario
        The plan's scenario (its ``epsilon`` is not used here; the margins are judged by the caller).
    result : Result
        A solved result with one trajectory per robot (unicycles need theta, v, omega).
    disturbance : Disturbance
    options : SimOptions

    Returns
    -------
    Execution

    Raises
    ------
    ParameterError
        Not solved, a robot without trajectory, a unicycle with a single-integrator trajectory.
    """
    sc, opt, dist = scenario, options, disturbance
    R, B = len(sc.robots), opt.runs
    N = B * R
    sub = opt.substeps
    dt = float(sc.dt)
    h = dt / sub
    t_plan = max((float(tr.t[-1]) for tr in result.trajectories), default=0.0)
    t_sim = t_plan + dist.jitter + opt.settle
    n_dt = int(math.ceil(t_sim / dt - 1e-9)) + 1
    n_steps = (n_dt - 1) * sub
    n_ref = n_steps + 1
    ref = _references(sc, result, n_ref, h)
    K = int(math.ceil((n_steps + _CHUNK_DT * sub) * h / dist.tau)) + 2
    ujit, nv, nw, ex, ey = _draws(opt.seed, K, B, R)

    robots = sc.robots
    r_of = np.tile(np.arange(R), B)  # agent -> robot
    run_of = np.repeat(np.arange(B), R)  # agent -> run
    base = r_of * n_ref
    RX, RY, RTH, RV, RW, RVX, RVY = (a.ravel() for a in ref)
    shift = np.rint(ujit.ravel() * dist.jitter / h).astype(np.int64)  # fine steps late (> 0) or early
    sizes = np.array([robots[r].size for r in r_of])
    isbox_r = np.array([rb.shape == "box" for rb in robots])
    isbox = isbox_r[r_of]
    groups = [(s, np.flatnonzero(isbox == (s == "box"))) for s in ("box", "disc")]
    groups = [(s, i) for s, i in groups if len(i)]
    uni_r = np.array([isinstance(rb.dynamics, Unicycle) for rb in robots])
    U = np.flatnonzero(uni_r[r_of])
    S_ = np.flatnonzero(~uni_r[r_of])

    def lim(attr, default=np.nan):
        return np.array([getattr(robots[r].dynamics, attr, default) for r in r_of], float)

    vmin, vmax, amax, wmax, almax = (lim(a)[U] for a in ("v_min", "v_max", "a_max", "omega_max", "alpha_max"))
    si_vmax = lim("v_max")[S_]
    si_inf = np.array([isinstance(robots[r].dynamics, SingleIntegrator) and robots[r].dynamics.norm == "inf"
                       for r in r_of])[S_]

    # start states: the plan's first sample (the scenario's start, at rest)
    X = RX[base].copy()
    Y = RY[base].copy()
    S = np.zeros((len(U), 5))
    S[:, 0], S[:, 1], S[:, 2] = X[U], Y[U], RTH[base[U]]
    uses = {k: np.zeros(N) for k in ("speed", "reverse", "omega", "accel", "alpha")}

    world = World(sc)
    pair_groups = []
    if R > 1:
        I, J = np.triu_indices(R, 1)
        keys = {}
        for i, j in zip(I, J):
            keys.setdefault((robots[i].shape, robots[i].size, robots[j].shape, robots[j].size), []).append((i, j))
        for (shi, si, shj, sj), ij in keys.items():
            ij = np.array(ij)
            pair_groups.append((ij[:, 0], ij[:, 1], shi, si, shj, sj))
    pair_min = np.full(B, math.inf)
    obs_min = np.full(B, math.inf)
    max_err = np.zeros(N)
    pos_dt = np.empty((n_dt, N, 2))
    err_dt = np.empty((n_dt, N))
    states = np.empty((n_steps + 1, N, 5)) if opt.record_states else None
    chunk = _CHUNK_DT * sub
    buf = np.empty((chunk + 1, N, 2))
    nb = 0
    vnoise = dist.speed
    wnoise = dist.turn
    epos = dist.position
    noise_k0 = -1
    for k in range(n_steps + 1):
        # ------------------------------------------------ evaluate the true state s_k
        if len(U):
            X[U], Y[U] = S[:, 0], S[:, 1]
        pi = base + min(k, n_ref - 1)
        dx, dy = X - RX[pi], Y - RY[pi]
        err = np.where(isbox, np.maximum(np.abs(dx), np.abs(dy)), np.hypot(dx, dy))
        np.maximum(max_err, err, out=max_err)
        if k % sub == 0:
            q = k // sub
            pos_dt[q, :, 0], pos_dt[q, :, 1] = X, Y
            err_dt[q] = err
        if states is not None:
            states[k, :, 0], states[k, :, 1] = X, Y
            if len(U):
                states[k, U, 2:] = S[:, 2:]
        if pair_groups:
            XY = np.stack([X, Y], axis=-1).reshape(B, R, 2)
            for I, J, shi, si, shj, sj in pair_groups:
                c = pair_clearance(XY[:, I], XY[:, J], shi, si, shj, sj)
                np.minimum(pair_min, c.min(axis=1), out=pair_min)
        if sc.dynamic_obstacles:
            for shape, idx in groups:
                P = np.stack([X[idx], Y[idx]], axis=1)
                c = world.dynamic_clearance(P, np.full(len(idx), k * h), shape, 0.0) - sizes[idx]
                np.minimum.at(obs_min, run_of[idx], c)
        buf[nb, :, 0], buf[nb, :, 1] = X, Y
        nb += 1
        if nb == chunk + 1 or k == n_steps:
            _static_min(world, buf[:nb], groups, sizes, run_of, obs_min)
            buf[0] = buf[nb - 1]  # the next chunk starts where this one ended
            nb = 1
        if k == n_steps:
            break
        # ------------------------------------------------ disturbances at t_k (chunks of knots)
        if k >= noise_k0 + chunk or noise_k0 < 0:
            noise_k0 = k
            s = (k + np.arange(chunk)) * h / dist.tau
            Nv, Nw = _knot_values(nv, s), _knot_values(nw, s)  # unit noises, scaled where used
            Ex, Ey = _knot_values(ex, s) * epos, _knot_values(ey, s) * epos
        c_ = k - noise_k0
        xh, yh = X + Ex[c_], Y + Ey[c_]
        ii = base + np.clip(k - shift, 0, n_ref - 1)
        # ------------------------------------------------ unicycles: Kanayama tracking, bounds, RK4
        if len(U):
            iu = ii[U]
            th, v, w = S[:, 2], S[:, 3], S[:, 4]
            ddx, ddy = RX[iu] - xh[U], RY[iu] - yh[U]
            c, s_ = np.cos(th), np.sin(th)
            e_x = c * ddx + s_ * ddy
            e_y = c * ddy - s_ * ddx
            e_th = RTH[iu] - th
            e_th = (e_th + math.pi) % (2.0 * math.pi) - math.pi
            # feed-forward: the plan's speed and turn rate at the END of the step (the robot reaches a
            # command within the step, so the value at its start would lag the plan by one step)
            inx = np.minimum(iu + 1, base[U] + n_ref - 1)
            vr = RV[inx]
            vc = vr * np.cos(e_th) + opt.kx * e_x + vnoise * Nv[c_][U]
            wc = RW[inx] + vr * (opt.ky * e_y + opt.ktheta * np.sin(e_th)) + wnoise * Nw[c_][U]
            vc = np.clip(vc, vmin, vmax)
            vn = np.clip(vc, v - amax * h, v + amax * h)
            wc = np.clip(wc, -wmax, wmax)
            wn = np.clip(wc, w - almax * h, w + almax * h)
            a, al = (vn - v) / h, (wn - w) / h
            uses["speed"][U] = np.maximum(uses["speed"][U], vn / vmax)
            uses["reverse"][U] = np.maximum(uses["reverse"][U], np.where(vmin < 0, vn / np.where(vmin < 0, vmin, -1.0), 0.0))
            uses["omega"][U] = np.maximum(uses["omega"][U], np.abs(wn) / wmax)
            uses["accel"][U] = np.maximum(uses["accel"][U], np.abs(a) / amax)
            uses["alpha"][U] = np.maximum(uses["alpha"][U], np.abs(al) / almax)
            S = rk4_step(S, a, al, h)
            S[:, 3], S[:, 4] = vn, wn  # exact: v and omega are the clipped commands, not v + h a rounded
        # ------------------------------------------------ single integrators: proportional tracking
        if len(S_):
            isi = ii[S_]
            ux = RVX[isi] + opt.kp * (RX[isi] - xh[S_]) + vnoise * Nv[c_][S_]
            uy = RVY[isi] + opt.kp * (RY[isi] - yh[S_]) + vnoise * Nw[c_][S_]
            n2 = np.hypot(ux, uy)
            f2 = np.where(n2 > si_vmax, si_vmax / np.maximum(n2, 1e-300), 1.0)
            ux = np.where(si_inf, np.clip(ux, -si_vmax, si_vmax), ux * f2)
            uy = np.where(si_inf, np.clip(uy, -si_vmax, si_vmax), uy * f2)
            sp = np.where(si_inf, np.maximum(np.abs(ux), np.abs(uy)), np.hypot(ux, uy))
            uses["speed"][S_] = np.maximum(uses["speed"][S_], sp / si_vmax)
            X[S_] += ux * h
            Y[S_] += uy * h
            if states is not None:
                states[k + 1, S_, 3] = sp
    if states is not None and len(S_):
        states[:, S_, 2] = 0.0
        states[:, S_, 4] = 0.0
        states[0, S_, 3] = 0.0
    for key in ("reverse", "omega", "accel", "alpha"):
        uses[key][S_] = np.nan

    t = np.arange(n_dt) * dt
    P = pos_dt.reshape(n_dt, B, R, 2).transpose(1, 2, 0, 3)
    goals = np.array([rb.goal_xy for rb in robots])
    gd = np.max(np.abs(P - goals[None, :, None, :]), axis=-1)  # (B, R, n)
    inside = gd <= sc.goal_radius
    reached = inside[:, :, t <= sc.horizon + 1e-9].any(axis=2) & inside[:, :, -1]
    return Execution(
        t=t, positions=P, tracking_error=err_dt.reshape(n_dt, B, R).transpose(1, 2, 0),
        max_tracking_error=max_err.reshape(B, R), pair_min=pair_min, obstacle_min=obs_min, reached=reached,
        jitter=(shift * h).reshape(B, R), bound_use={k: v.reshape(B, R) for k, v in uses.items()},
        states=None if states is None else states.reshape(n_steps + 1, B, R, 5).transpose(1, 2, 0, 3), h=h)
